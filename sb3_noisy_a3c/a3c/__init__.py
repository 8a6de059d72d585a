from sb3_noisy_a3c.a3c.a3c import NoisyA3C, NonFiniteLossError

__all__ = ["NoisyA3C", "NonFiniteLossError"]
