//! Benchmarks live in `benches/engine.rs`; run them with `cargo bench -p smc_benches`.
