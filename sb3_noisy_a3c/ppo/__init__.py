from sb3_noisy_a3c.ppo.ppo import NoisyPPO

__all__ = ["NoisyPPO"]
