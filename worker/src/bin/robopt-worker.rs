//! The robopt worker process. Until the pool exists it only tells its version.

fn main() {
    println!(
        "robopt-worker {} (the worker pool is not built yet; use `robopt ... --workers 0`)",
        env!("CARGO_PKG_VERSION")
    );
}
