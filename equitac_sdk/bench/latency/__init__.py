"""Speed benchmarks (docs/performance.md): end to end (`bench latency`), estimator, reconstructor,
batch throughput, and the busy-core load they can run under."""
