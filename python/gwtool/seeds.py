"""Seeds are 32-bit words, 0 .. 2**32 - 1: what numpy's SeedSequence entropy words, torch.manual_seed and the
episode seed hash (gwtool.train.envs.episode_seed) take without overflow or aliasing."""

SEED_MAX = 2**32 - 1
