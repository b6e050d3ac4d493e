//! Dense matrix products on the CPU, through the `gemm` crate (the kernels dfdx's own
//! `matmul` uses), behind bounds-checked matrix views.

use super::Float;
use gemm::Parallelism;

/// A read-only matrix over a slice: element `(i, j)` is `data[i * row_stride + j * col_stride]`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MatRef<'a, E> {
    data: &'a [E],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

impl<'a, E> MatRef<'a, E> {
    /// The row-major `rows x cols` matrix stored at the start of `data`.
    pub(crate) fn row_major(data: &'a [E], rows: usize, cols: usize) -> Self {
        assert!(
            data.len() >= rows * cols,
            "a {rows}x{cols} matrix needs {} values, the slice has {}",
            rows * cols,
            data.len()
        );
        MatRef {
            data,
            rows,
            cols,
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// The transpose, as a view of the same data.
    pub(crate) fn t(self) -> Self {
        MatRef {
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
            ..self
        }
    }
}

/// A writable row-major `rows x cols` matrix stored at the start of a slice.
#[derive(Debug)]
pub(crate) struct MatMut<'a, E> {
    data: &'a mut [E],
    rows: usize,
    cols: usize,
}

impl<'a, E> MatMut<'a, E> {
    /// The row-major `rows x cols` matrix stored at the start of `data`.
    pub(crate) fn row_major(data: &'a mut [E], rows: usize, cols: usize) -> Self {
        assert!(
            data.len() >= rows * cols,
            "a {rows}x{cols} matrix needs {} values, the slice has {}",
            rows * cols,
            data.len()
        );
        MatMut { data, rows, cols }
    }
}

/// `dst = a · b`, or `dst += a · b` when `accumulate`, on up to `threads` threads.
///
/// # Panics
/// When the shapes do not match.
pub(crate) fn matmul<E: Float>(
    dst: MatMut<'_, E>,
    accumulate: bool,
    a: MatRef<'_, E>,
    b: MatRef<'_, E>,
    threads: usize,
) {
    assert_eq!(
        (dst.rows, dst.cols, a.cols),
        (a.rows, b.cols, b.rows),
        "matmul of a {}x{} by a {}x{} matrix into a {}x{} one",
        a.rows,
        a.cols,
        b.rows,
        b.cols,
        dst.rows,
        dst.cols
    );
    if dst.rows == 0 || dst.cols == 0 {
        return;
    }
    let parallelism = if threads > 1 {
        Parallelism::Rayon(threads)
    } else {
        Parallelism::None
    };
    // SAFETY: the constructors checked that every element of the row-major `dst` and of the
    // untransposed `a` and `b` lies inside its slice (a transpose addresses the same
    // elements), `dst` is borrowed mutably so it aliases neither input, and gemm reads and
    // writes only the elements of the matrices it is given.
    unsafe {
        gemm::gemm(
            dst.rows,
            dst.cols,
            a.cols,
            dst.data.as_mut_ptr(),
            1,
            dst.cols as isize,
            accumulate,
            a.data.as_ptr(),
            a.col_stride as isize,
            a.row_stride as isize,
            b.data.as_ptr(),
            b.col_stride as isize,
            b.row_stride as isize,
            E::one(),
            E::one(),
            false,
            false,
            false,
            parallelism,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: &[f64], b: &[f64], m: usize, k: usize, n: usize) -> Vec<f64> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k).map(|l| a[i * k + l] * b[l * n + j]).sum();
            }
        }
        c
    }

    fn assert_close(got: &[f64], want: &[f64]) {
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn products_and_transposes_match_the_naive_loop() {
        let (m, k, n) = (5, 3, 4);
        let a: Vec<f64> = (0..m * k).map(|i| i as f64 * 0.5 - 2.0).collect();
        let b: Vec<f64> = (0..k * n).map(|i| (i as f64).sin()).collect();
        let want = naive(&a, &b, m, k, n);

        let mut c = vec![1.0; m * n];
        matmul(
            MatMut::row_major(&mut c, m, n),
            false,
            MatRef::row_major(&a, m, k),
            MatRef::row_major(&b, k, n),
            1,
        );
        assert_close(&c, &want);

        // c += a·b, through (bᵀ)ᵀ.
        let bt: Vec<f64> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
        matmul(
            MatMut::row_major(&mut c, m, n),
            true,
            MatRef::row_major(&a, m, k),
            MatRef::row_major(&bt, n, k).t(),
            2,
        );
        let twice: Vec<f64> = want.iter().map(|x| 2.0 * x).collect();
        assert_close(&c, &twice);
    }

    #[test]
    #[should_panic(expected = "matmul of a 2x3 by a 2x3 matrix")]
    fn mismatched_shapes_panic() {
        let x = [0.0f32; 6];
        let mut out = [0.0f32; 4];
        matmul(
            MatMut::row_major(&mut out, 2, 2),
            false,
            MatRef::row_major(&x, 2, 3),
            MatRef::row_major(&x, 2, 3),
            1,
        );
    }
}
