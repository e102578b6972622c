//! The linear layers' f32 products on the CPU through OpenBLAS (feature `openblas`).
//!
//! Why: on the 2-core AVX-512 machines this project is measured on, OpenBLAS's `sgemm`
//! multiplies the model's shapes at 180–186 GFLOP/s where the `gemm` crate under candle
//! reaches 145–165, and the matrix products are 80–85 % of a step (README, Performance).
//!
//! How: OpenBLAS runs single-threaded (set once, before the first call) and rayon splits
//! the work, so there is one pool of threads and nothing spins beside it: a product of
//! many rows splits by rows (each task `sgemm`s its rows against the whole weight, which
//! the two cores share in the last-level cache), a single row (one decoded token) splits
//! by output features (each task `sgemv`s its slice of the weight; decoding streams every
//! weight from memory once per token). The weight stays as the checkpoint stores it,
//! `W` (out, in) row-major, read transposed by BLAS: no transposed copy at load.
//!
//! Linking: `libopenblas` from the system (Debian/Ubuntu `libopenblas-dev`), found by
//! pkg-config in the crate's build script.

use std::mem::MaybeUninit;
use std::sync::Once;

use candle_core::{Error, Result};
use cblas_sys::{CBLAS_LAYOUT, CBLAS_TRANSPOSE, cblas_sgemm, cblas_sgemv};
use rayon::prelude::*;

#[allow(unsafe_code)]
unsafe extern "C" {
    /// OpenBLAS's own thread count (0.3.x; not part of CBLAS).
    fn openblas_set_num_threads(threads: std::ffi::c_int);
}

static SINGLE_THREADED: Once = Once::new();

/// BLAS dimensions are C `int`s.
fn dim(v: usize, what: &str) -> Result<i32> {
    i32::try_from(v).map_err(|_| Error::Msg(format!("blas: {what} = {v} exceeds a C int")))
}

/// `x` (rows, inp) times `wᵀ`, `w` (out, inp) row-major: a new (rows, out) row-major
/// buffer. Both slices are checked against the shape.
pub(crate) fn x_wt(x: &[f32], rows: usize, w: &[f32], out: usize, inp: usize) -> Result<Vec<f32>> {
    if x.len() != rows * inp || w.len() != out * inp {
        return Err(Error::Msg(format!(
            "blas: {} input values for {rows}x{inp}, {} weight values for {out}x{inp}",
            x.len(),
            w.len()
        )));
    }
    let (_, _, _) = (
        dim(rows, "rows")?,
        dim(out, "outputs")?,
        dim(inp, "inputs")?,
    );
    SINGLE_THREADED.call_once(|| {
        // SAFETY: a plain setter of OpenBLAS's global thread count, called once before
        // any product runs.
        #[allow(unsafe_code)]
        unsafe {
            openblas_set_num_threads(1);
        }
    });
    let mut y: Vec<f32> = Vec::with_capacity(rows * out);
    if rows * out == 0 {
        return Ok(y);
    }
    if inp == 0 {
        y.resize(rows * out, 0.0);
        return Ok(y);
    }
    let threads = rayon::current_num_threads().max(1);
    let cells = &mut y.spare_capacity_mut()[..rows * out];
    if rows == 1 {
        let step = out.div_ceil(threads);
        cells
            .par_chunks_mut(step)
            .zip(w.par_chunks(step * inp))
            .for_each(|(y, w)| gemv(y, w, x, inp));
    } else {
        let step = rows.div_ceil(threads);
        cells
            .par_chunks_mut(step * out)
            .zip(x.par_chunks(step * inp))
            .for_each(|(y, x)| gemm(y, x, w, out, inp));
    }
    // SAFETY: the chunks above cover all `rows * out` cells, and `sgemm`/`sgemv` with
    // beta = 0 write every element of their output (BLAS: "when beta is zero, y/C need
    // not be set on input").
    #[allow(unsafe_code)]
    unsafe {
        y.set_len(rows * out);
    }
    Ok(y)
}

/// `y` (w.len() / inp) = `w` (rows of `inp`) · `x` (inp), on this thread.
fn gemv(y: &mut [MaybeUninit<f32>], w: &[f32], x: &[f32], inp: usize) {
    let n = w.len() / inp;
    debug_assert_eq!(y.len(), n);
    // SAFETY: `w` holds n rows of `inp` contiguous values (lda = inp), `x` holds `inp`
    // values, `y` has room for n values and is exclusively borrowed; all sizes fit a C
    // int (checked in `x_wt`); beta = 0, so `y` is only written.
    #[allow(unsafe_code)]
    unsafe {
        cblas_sgemv(
            CBLAS_LAYOUT::CblasRowMajor,
            CBLAS_TRANSPOSE::CblasNoTrans,
            n as i32,
            inp as i32,
            1.0,
            w.as_ptr(),
            inp as i32,
            x.as_ptr(),
            1,
            0.0,
            y.as_mut_ptr().cast::<f32>(),
            1,
        );
    }
}

/// `y` (x.len() / inp, out) = `x` · `wᵀ`, on this thread.
fn gemm(y: &mut [MaybeUninit<f32>], x: &[f32], w: &[f32], out: usize, inp: usize) {
    let m = x.len() / inp;
    debug_assert_eq!(y.len(), m * out);
    // SAFETY: `x` is m×inp row-major (lda = inp), `w` is out×inp row-major read
    // transposed (ldb = inp), `y` has room for m×out values (ldc = out) and is
    // exclusively borrowed; sizes fit a C int (checked in `x_wt`); beta = 0, so `y`
    // is only written.
    #[allow(unsafe_code)]
    unsafe {
        cblas_sgemm(
            CBLAS_LAYOUT::CblasRowMajor,
            CBLAS_TRANSPOSE::CblasNoTrans,
            CBLAS_TRANSPOSE::CblasTrans,
            m as i32,
            out as i32,
            inp as i32,
            1.0,
            x.as_ptr(),
            inp as i32,
            w.as_ptr(),
            inp as i32,
            0.0,
            y.as_mut_ptr().cast::<f32>(),
            out as i32,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(x: &[f32], rows: usize, w: &[f32], out: usize, inp: usize) -> Vec<f32> {
        (0..rows * out)
            .map(|i| {
                let (r, o) = (i / out, i % out);
                (0..inp).map(|j| x[r * inp + j] * w[o * inp + j]).sum()
            })
            .collect()
    }

    #[test]
    fn products_of_any_row_count_equal_the_definition() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        for (rows, out, inp) in [(1, 1, 1), (1, 130, 17), (2, 5, 3), (7, 64, 33), (100, 3, 9)] {
            let x: Vec<f32> = (0..rows * inp).map(|i| (i % 13) as f32 - 6.0).collect();
            let w: Vec<f32> = (0..out * inp).map(|i| (i % 7) as f32 * 0.5 - 1.0).collect();
            let got = pool.install(|| x_wt(&x, rows, &w, out, inp)).unwrap();
            assert_eq!(
                got,
                naive(&x, rows, &w, out, inp),
                "{rows}x{inp} · ({out}x{inp})ᵀ"
            );
        }
    }

    #[test]
    fn mismatched_shapes_and_empty_products_are_handled() {
        let err = x_wt(&[1.0; 5], 2, &[1.0; 6], 2, 3).unwrap_err();
        assert!(err.to_string().contains("5 input values for 2x3"), "{err}");
        assert_eq!(x_wt(&[], 0, &[1.0; 6], 2, 3).unwrap(), Vec::<f32>::new());
        assert_eq!(x_wt(&[], 2, &[], 3, 0).unwrap(), vec![0.0; 6]);
    }
}
