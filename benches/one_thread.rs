//! The MADDPG benches run on one thread, as their figures are measured and documented.

use criterion::Criterion;

/// Runs `benches` under criterion (with the command line's options) after setting
/// `RAYON_NUM_THREADS` and `CANDLE_NUM_THREADS` to 1 where they are unset: before candle's first
/// matmul, since candle reads the variable on every product.
pub fn main_on_one_thread(benches: impl FnOnce(&mut Criterion)) {
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        if std::env::var_os(var).is_none() {
            std::env::set_var(var, "1");
        }
    }
    let mut c = Criterion::default().configure_from_args();
    benches(&mut c);
    c.final_summary();
}
