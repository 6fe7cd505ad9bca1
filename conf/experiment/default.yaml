# @package _global_
# The default run: the schema's defaults (train.total_frames=10.24M, a log row every 256k frames, a
# greedy evaluation every 1.024M, a checkpoint every 2.048M), after any env x algo tuning in
# conf/tuning/. With algo=ippo on tiny-2ag this takes about 5 minutes on 2 CPU cores (random
# play: 0.05); IPPO is seed-sensitive here, see benchmarks/README.md.
