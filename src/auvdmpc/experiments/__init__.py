"""Jobs built on the closed loop: single runs, the paper's experiments, sweeps, benchmarks."""
