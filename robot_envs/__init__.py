"""robosuite-derived human-to-robot cup handover environments (paper Sec. III-A and IV)."""
