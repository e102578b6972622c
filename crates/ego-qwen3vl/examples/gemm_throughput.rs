//! f32 matrix-product throughput of the CPU backends on the model's shapes, side by side:
//! the `gemm` crate as candle calls it (its own rayon split) and, built with
//! `--features openblas`, `OpenBLAS` single-threaded under a rayon split by rows (what
//! `ego-qwen3vl` does with the feature). Compare with `PyTorch` on the same machine:
//! `torch.set_num_threads(N); a @ b` for the same shapes.
//!
//! ```text
//! cargo run --release -p ego-qwen3vl --features openblas --example gemm_throughput
//! ```
//!
//! Prints GFLOP/s, best of 4 after a warm-up, for x (m×k) · Wᵀ (W: n×k).

use std::time::Instant;

// The library carries the link to the system OpenBLAS (its build script).
#[cfg(feature = "openblas")]
use ego_qwen3vl as _;
#[cfg(feature = "openblas")]
use rayon::prelude::*;

fn best_of(mut f: impl FnMut()) -> f64 {
    f();
    (0..4)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// `c` (m×n) = `a` (m×k) · `bt` (k×n, the weight stored transposed, as the default
/// build keeps it), through the `gemm` crate on all rayon threads.
fn gemm_crate(m: usize, n: usize, k: usize, a: &[f32], bt: &[f32], c: &mut [f32]) {
    assert!(a.len() == m * k && bt.len() == k * n && c.len() == m * n);
    // SAFETY: the three buffers have the sizes of their row-major shapes (checked above);
    // `c` is exclusively borrowed and aliases neither input.
    #[allow(unsafe_code)]
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.as_ptr(),
            1,
            k as isize,
            bt.as_ptr(),
            1,
            n as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::Rayon(rayon::current_num_threads()),
        );
    }
}

/// `c` (m×n) = `a` (m×k) · `w`ᵀ (w: n×k), `OpenBLAS` on one thread per rayon task.
#[cfg(feature = "openblas")]
fn openblas_split(m: usize, n: usize, k: usize, a: &[f32], w: &[f32], c: &mut [f32]) {
    use cblas_sys::{CBLAS_LAYOUT, CBLAS_TRANSPOSE, cblas_sgemm};
    assert!(a.len() == m * k && w.len() == n * k && c.len() == m * n);
    let rows = m.div_ceil(rayon::current_num_threads());
    c.par_chunks_mut(rows * n)
        .zip(a.par_chunks(rows * k))
        .for_each(|(c, a)| {
            let mi = a.len() / k;
            // SAFETY: `a` is mi×k, `w` n×k (read transposed), `c` mi×n, all row-major and
            // in bounds (the chunks above), `c` exclusively borrowed.
            #[allow(unsafe_code)]
            unsafe {
                cblas_sgemm(
                    CBLAS_LAYOUT::CblasRowMajor,
                    CBLAS_TRANSPOSE::CblasNoTrans,
                    CBLAS_TRANSPOSE::CblasTrans,
                    mi as i32,
                    n as i32,
                    k as i32,
                    1.0,
                    a.as_ptr(),
                    k as i32,
                    w.as_ptr(),
                    k as i32,
                    0.0,
                    c.as_mut_ptr(),
                    n as i32,
                );
            }
        });
}

#[cfg(feature = "openblas")]
#[allow(unsafe_code)]
unsafe extern "C" {
    fn openblas_set_num_threads(threads: std::ffi::c_int);
}

fn main() {
    #[cfg(feature = "openblas")]
    // SAFETY: a plain setter of OpenBLAS's thread count, before any product.
    #[allow(unsafe_code)]
    unsafe {
        openblas_set_num_threads(1);
    }
    println!(
        "{} rayon threads; GFLOP/s, best of 4",
        rayon::current_num_threads()
    );
    // Prefill and vision shapes of the `small`/2B presets: tokens x (in -> out).
    for (m, k, n) in [
        (1947, 2048, 2048),
        (1947, 2048, 6144),
        (1947, 6144, 2048),
        (6800, 1024, 3072),
        (6800, 1024, 4096),
        (6800, 4096, 1024),
    ] {
        let a: Vec<f32> = (0..m * k).map(|i| (i % 97) as f32 * 0.01).collect();
        let w: Vec<f32> = (0..n * k).map(|i| (i % 89) as f32 * 0.01).collect();
        let mut c = vec![0f32; m * n];
        let flop = 2.0 * (m * n * k) as f64 / 1e9;
        let t = best_of(|| gemm_crate(m, n, k, &a, &w, &mut c));
        print!("{m}x{k} -> {n}: gemm crate {:.0}", flop / t);
        #[cfg(feature = "openblas")]
        {
            let t = best_of(|| openblas_split(m, n, k, &a, &w, &mut c));
            print!(", OpenBLAS {:.0}", flop / t);
        }
        println!();
    }
}
