//! Matrix products on the CPU behind bounds-checked matrix views: [`gathered_matmul`],
//! whose left operand is gathered from a slice through tables of offsets (the patches of a
//! convolution, read in place). For f32 on the AVX-512 and AVX2 paths ([`KernelPath`]) the
//! micro-kernels of [`avx512`] or [`avx2`] compute it, blocked by [`blocked`]; otherwise
//! (the portable path, and f64) a tile at a time is copied out for [`matmul`], the dense
//! product of the `gemm` crate (the kernels dfdx's own `matmul` uses).

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
#[cfg(target_arch = "x86_64")]
mod blocked;
#[cfg(target_arch = "x86_64")]
mod narrow;

use super::buffer::Buffer;
use super::simd::KernelPath;
use super::Float;
use gemm::Parallelism;
use rayon::prelude::*;
use std::sync::OnceLock;

/// Checks that a slice of `len` values holds a `rows x cols` matrix.
///
/// # Panics
/// When it does not.
fn check_len(len: usize, rows: usize, cols: usize) {
    assert!(
        len >= rows * cols,
        "a {rows}x{cols} matrix needs {} values, the slice has {len}",
        rows * cols
    );
}

/// Where the values of a matrix that several products read (a convolution's kernel, once
/// per chunk of images) are kept packed for the kernels that take `b` packed, made by the
/// first product that needs them (see [`MatRef::with_packed`]).
#[derive(Debug, Default)]
pub(crate) struct Packed(OnceLock<Buffer<f32>>);

/// A read-only row-major `rows x cols` matrix stored at the start of a slice.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MatRef<'a, E> {
    data: &'a [E],
    rows: usize,
    cols: usize,
    /// Where its packed values are kept between products, if they are.
    packed: Option<&'a Packed>,
}

impl<'a, E> MatRef<'a, E> {
    /// The row-major `rows x cols` matrix stored at the start of `data`.
    pub(crate) fn row_major(data: &'a [E], rows: usize, cols: usize) -> Self {
        check_len(data.len(), rows, cols);
        MatRef {
            data,
            rows,
            cols,
            packed: None,
        }
    }

    /// This matrix, its values packed for the kernels kept in `packed` by the first product
    /// that packs them and read from there by the next. `packed` must serve this matrix
    /// (these values) alone.
    pub(crate) fn with_packed(self, packed: &'a Packed) -> Self {
        MatRef {
            packed: Some(packed),
            ..self
        }
    }

    /// This matrix of f32 values, when `E` is f32.
    #[cfg(target_arch = "x86_64")]
    fn as_f32(self) -> Option<MatRef<'a, f32>>
    where
        E: Float,
    {
        let (rows, cols, packed) = (self.rows, self.cols, self.packed);
        Some(MatRef {
            data: E::as_f32(self.data)?,
            rows,
            cols,
            packed,
        })
    }

    /// The number of columns.
    pub(crate) fn cols(&self) -> usize {
        self.cols
    }

    /// Rows `rows` of this matrix (another matrix: without its packed values).
    pub(crate) fn row_range(self, rows: std::ops::Range<usize>) -> Self {
        assert!(
            rows.end <= self.rows,
            "rows {rows:?} of a {}-row matrix",
            self.rows
        );
        MatRef::row_major(&self.data[rows.start * self.cols..], rows.len(), self.cols)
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
        check_len(data.len(), rows, cols);
        MatMut { data, rows, cols }
    }

    /// The values of the matrix, row after row.
    pub(crate) fn into_data(self) -> &'a mut [E] {
        &mut self.data[..self.rows * self.cols]
    }
}

/// `dst = a · b`, or `dst += a · b` when `accumulate`, on up to `threads` threads.
///
/// # Panics
/// When the shapes do not match.
fn matmul<E: Float>(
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
    // SAFETY: the constructors checked that every element of the row-major `dst`, `a` and
    // `b` lies inside its slice, `dst` is borrowed mutably so it aliases neither input, and
    // gemm reads and writes only the elements of the matrices it is given.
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
            1,
            a.cols as isize,
            b.data.as_ptr(),
            1,
            b.cols as isize,
            E::one(),
            E::one(),
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// A read-only matrix gathered from a slice: element `(i, j)` is `data[rows[i] + cols[j]]`
/// (for the patches of a convolution: the offsets of their corners and of their taps).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Gathered<'a, E> {
    data: &'a [E],
    rows: &'a [usize],
    cols: &'a [usize],
}

impl<'a, E> Gathered<'a, E> {
    /// The matrix of `data` with the offsets `rows` of its rows and `cols` of its columns.
    ///
    /// # Panics
    /// When an element lies outside `data`.
    pub(crate) fn new(data: &'a [E], rows: &'a [usize], cols: &'a [usize]) -> Self {
        if let (Some(r), Some(c)) = (rows.iter().max(), cols.iter().max()) {
            assert!(
                r + c < data.len(),
                "a gathered matrix reads offset {}, the slice has {} values",
                r + c,
                data.len()
            );
        }
        Gathered { data, rows, cols }
    }

    /// The transpose, gathered from the same data.
    pub(crate) fn t(self) -> Self {
        Gathered {
            rows: self.cols,
            cols: self.rows,
            ..self
        }
    }

    /// This matrix of f32 values, when `E` is f32.
    #[cfg(target_arch = "x86_64")]
    fn as_f32(self) -> Option<Gathered<'a, f32>>
    where
        E: Float,
    {
        Some(Gathered {
            data: E::as_f32(self.data)?,
            rows: self.rows,
            cols: self.cols,
        })
    }
}

/// The values of a product's destination, shared by threads that write disjoint columns.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct SharedDst(*mut f32);

// SAFETY: the threads it is shared with access disjoint elements (see its use).
#[cfg(target_arch = "x86_64")]
unsafe impl Send for SharedDst {}
// SAFETY: as for `Send`: the threads access disjoint elements.
#[cfg(target_arch = "x86_64")]
unsafe impl Sync for SharedDst {}

#[cfg(target_arch = "x86_64")]
impl SharedDst {
    /// The pointer (a method, so that closures capture the whole, shareable value).
    fn ptr(self) -> *mut f32 {
        self.0
    }
}

/// Values of the tiles of a gathered matrix that [`gathered_matmul`] copies out for
/// [`matmul`] (256 KiB of f32), at most.
const GATHER_TILE: usize = 1 << 16;

/// Rows of a writable row-major matrix picked by a table: row `i` of the view is row
/// `rows[i]` of the matrix.
#[derive(Debug)]
pub(crate) struct RowsMut<'a, E> {
    data: &'a mut [E],
    cols: usize,
    rows: &'a [usize],
}

impl<'a, E> RowsMut<'a, E> {
    /// Rows `rows` of the row-major matrix of `cols` columns stored at the start of `data`.
    ///
    /// # Panics
    /// When the rows are not in increasing order (each at most once) or a row lies outside
    /// `data`.
    pub(crate) fn new(data: &'a mut [E], cols: usize, rows: &'a [usize]) -> Self {
        assert!(
            rows.windows(2).all(|w| w[0] < w[1]),
            "the rows of a matrix view must increase"
        );
        if let Some(&last) = rows.last() {
            check_len(data.len(), last + 1, cols);
        }
        RowsMut { data, cols, rows }
    }
}

/// `dst = a · b`, or `dst += a · b` when `accumulate`, on up to `threads` threads, by the
/// kernels of `path` (for f32; other types take the portable path). Every element of `dst`
/// is the same sum in the same order on any number of threads.
///
/// # Panics
/// When the shapes do not match, or the CPU cannot run `path`.
pub(crate) fn gathered_matmul<E: Float>(
    path: KernelPath,
    dst: MatMut<'_, E>,
    accumulate: bool,
    a: Gathered<'_, E>,
    b: MatRef<'_, E>,
    threads: usize,
) {
    check_shapes((dst.rows, dst.cols), a, b);
    product(path, (dst.data, None), accumulate, a, b, threads);
}

/// [`gathered_matmul`] into rows of a matrix picked by a table: row `i` of the product is
/// row `dst.rows[i]` of the matrix, whose other rows are left as they are.
///
/// # Panics
/// When the shapes do not match, or the CPU cannot run `path`.
pub(crate) fn gathered_matmul_rows<E: Float>(
    path: KernelPath,
    dst: RowsMut<'_, E>,
    accumulate: bool,
    a: Gathered<'_, E>,
    b: MatRef<'_, E>,
    threads: usize,
) {
    check_shapes((dst.rows.len(), dst.cols), a, b);
    product(path, (dst.data, Some(dst.rows)), accumulate, a, b, threads);
}

/// `dst += aᵀ · b` (the transpose of the gathered `a`: `dst` of `a.cols.len() x b.cols`
/// values, `b` of `a.rows.len()` rows), as [`gathered_matmul`] of `a.t()`; for f32 on the
/// AVX-512 path, when `b` has at most 32 columns and `a`'s columns come in runs of
/// consecutive offsets that fill more of a vector's lanes than `b`'s columns do
/// ([`narrow`]: the kernel gradients of narrow layers), as the transpose of `bᵀ · a`. Every element of `dst` is the same sum in the
/// same order on any number of threads.
///
/// # Panics
/// When the shapes do not match, or the CPU cannot run `path`.
pub(crate) fn add_transposed_matmul<E: Float>(
    path: KernelPath,
    dst: MatMut<'_, E>,
    a: Gathered<'_, E>,
    b: MatRef<'_, E>,
    threads: usize,
) {
    let a_t = a.t();
    check_shapes((dst.rows, dst.cols), a_t, b);
    #[cfg(target_arch = "x86_64")]
    if path == KernelPath::Avx512 && b.cols <= narrow::MOST_COLUMNS && !a.rows.is_empty() {
        assert!(
            path.is_available(),
            "the CPU cannot run the {path:?} kernels"
        );
        let vectors = narrow::Vectors::of(a.cols).filter(|v| v.pay_for(b.cols));
        if let (Some(vectors), Some(a), Some(b)) = (vectors, a.as_f32(), b.as_f32()) {
            let data = E::as_f32_mut(dst.data).expect("f32 like `a` and `b`");
            // SAFETY: the CPU has AVX-512F (checked above); the shapes match (checked above)
            // and `dst` is borrowed mutably, so no other thread accesses it.
            unsafe { narrow::add_transposed(data, a, b, &vectors, threads) };
            return;
        }
    }
    gathered_matmul(path, dst, true, a_t, b, threads);
}

/// Checks that a destination of `rows x cols` values takes the product `a · b`.
///
/// # Panics
/// When it does not.
fn check_shapes<E>((rows, cols): (usize, usize), a: Gathered<'_, E>, b: MatRef<'_, E>) {
    let (m, k, n) = (a.rows.len(), a.cols.len(), b.cols);
    assert_eq!(
        (rows, cols, k),
        (m, n, b.rows),
        "matmul of a {m}x{k} by a {}x{n} matrix into a {rows}x{cols} one",
        b.rows,
    );
}

/// The product of [`gathered_matmul`] (`dst_rows`: `None`) or [`gathered_matmul_rows`]
/// into `dst` (its rows `dst_rows`, of `b.cols` values each), the shapes checked.
fn product<E: Float>(
    path: KernelPath,
    (dst, dst_rows): (&mut [E], Option<&[usize]>),
    accumulate: bool,
    a: Gathered<'_, E>,
    b: MatRef<'_, E>,
    threads: usize,
) {
    assert!(
        path.is_available(),
        "the CPU cannot run the {path:?} kernels"
    );
    let (m, n) = (a.rows.len(), b.cols);
    if m == 0 || n == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let family = match path {
            KernelPath::Portable => None,
            KernelPath::Avx2 => Some(&avx2::FAMILY),
            KernelPath::Avx512 => Some(&avx512::FAMILY),
        };
        if let (Some(family), Some(a), Some(b)) = (family, a.as_f32(), b.as_f32()) {
            if let Some(data) = E::as_f32_mut(dst) {
                let dst = SharedDst(data.as_mut_ptr());
                // Parts for the threads, each element computed alike in any: runs of whole
                // groups of 16 columns for wide products (each thread then reads its share
                // of `b`), otherwise runs of whole rows.
                let parts = threads.max(1);
                if parts > 1 && n >= 32 * parts {
                    let per_part = n.div_ceil(16).div_ceil(parts) * 16;
                    (0..n.div_ceil(per_part)).into_par_iter().for_each(|part| {
                        let cols = part * per_part..((part + 1) * per_part).min(n);
                        // SAFETY: the CPU runs `path` (checked above); `dst` holds the rows
                        // of the product (its views checked), and each part writes its own
                        // columns.
                        unsafe {
                            blocked::matmul(family, (dst.ptr(), dst_rows), cols, accumulate, a, b)
                        };
                    });
                } else {
                    let rows_per_part = m.div_ceil(parts);
                    (0..m.div_ceil(rows_per_part))
                        .into_par_iter()
                        .for_each(|part| {
                            let rows = part * rows_per_part..((part + 1) * rows_per_part).min(m);
                            let a = Gathered {
                                rows: &a.rows[rows.clone()],
                                ..a
                            };
                            let part_dst = match dst_rows {
                                Some(table) => (dst.ptr(), Some(&table[rows])),
                                // SAFETY: row `rows.start` lies inside the product.
                                None => (unsafe { dst.ptr().add(rows.start * n) }, None),
                            };
                            // SAFETY: the CPU runs `path` (checked above); `dst` holds the
                            // rows of the product (its views checked), and each part writes
                            // its own rows (a table's are distinct).
                            unsafe { blocked::matmul(family, part_dst, 0..n, accumulate, a, b) };
                        });
                }
                return;
            }
        }
    }
    match dst_rows {
        None => tiled(&mut dst[..m * n], accumulate, a, b, threads),
        Some(table) => {
            let mut rows = Buffer::reused(m * n);
            tiled(&mut rows, false, a, b, threads);
            for (&row, values) in table.iter().zip(rows.chunks_exact(n)) {
                let dst = &mut dst[row * n..(row + 1) * n];
                for (d, v) in dst.iter_mut().zip(values) {
                    *d = if accumulate { *d + *v } else { *v };
                }
            }
        }
    }
}

/// `dst = a · b`, or `dst += a · b` when `accumulate` (`dst` of `a.rows.len() x b.cols`
/// values), on up to `threads` threads: tiles of the gathered matrix, copied out for
/// [`matmul`], whole rows when they fit, else runs of columns (terms), whose products add
/// up.
fn tiled<E: Float>(
    dst: &mut [E],
    accumulate: bool,
    a: Gathered<'_, E>,
    b: MatRef<'_, E>,
    threads: usize,
) {
    let (m, k, n) = (a.rows.len(), a.cols.len(), b.cols);
    let tile_cols = k.clamp(1, GATHER_TILE);
    let tile_rows = (GATHER_TILE / tile_cols).clamp(1, m);
    let mut tile = Buffer::reused(tile_rows * tile_cols);
    for first_row in (0..m).step_by(tile_rows) {
        let rows = &a.rows[first_row..(first_row + tile_rows).min(m)];
        let dst_rows = &mut dst[first_row * n..(first_row + rows.len()) * n];
        for first_col in (0..k.max(1)).step_by(tile_cols) {
            let cols = &a.cols[first_col.min(k)..(first_col + tile_cols).min(k)];
            let tile = &mut tile[..rows.len() * cols.len()];
            for (tile_row, &row) in tile.chunks_exact_mut(cols.len().max(1)).zip(rows) {
                for (t, &col) in tile_row.iter_mut().zip(cols) {
                    *t = a.data[row + col];
                }
            }
            matmul(
                MatMut::row_major(dst_rows, rows.len(), n),
                accumulate || first_col > 0,
                MatRef::row_major(tile, rows.len(), cols.len()),
                b.row_range(first_col.min(k)..first_col.min(k) + cols.len()),
                threads,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::available_paths;
    use crate::test_values::values;
    use KernelPath::Portable;

    /// `a · b` for row-major `a` (`m x k`) and `b` (`k x n`).
    fn naive(a: &[f64], b: &[f64], m: usize, k: usize, n: usize) -> Vec<f64> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k).map(|l| a[i * k + l] * b[l * n + j]).sum();
            }
        }
        c
    }

    /// `dst (+)= a · b` for `a` gathered from `data`, in `E`, on `threads` threads, from a
    /// `dst` of ones (accumulating) or NaNs (overwriting).
    fn gathered<E: Float>(
        path: KernelPath,
        data: &[f64],
        (rows, cols): (&[usize], &[usize]),
        b: &[f64],
        accumulate: bool,
        threads: usize,
    ) -> Vec<f64> {
        let cast = |v: &[f64]| {
            v.iter()
                .map(|&x| E::from_f64(x).unwrap())
                .collect::<Vec<E>>()
        };
        let (m, k) = (rows.len(), cols.len());
        let n = b.len() / k.max(1);
        let start = if accumulate { E::one() } else { E::nan() };
        let (data, b) = (cast(data), cast(b));
        let mut c = vec![start; m * n];
        let a = Gathered::new(&data, rows, cols);
        let dst = MatMut::row_major(&mut c, m, n);
        let b = MatRef::row_major(&b, k, n);
        gathered_matmul(path, dst, accumulate, a, b, threads);
        c.iter().map(|x| x.to_f64().unwrap()).collect()
    }

    /// Every shape of the f32 kernels' blocks and tails (rows not a multiple of the block's,
    /// columns not of 8 or 16, panels of one to four vectors and more, no terms) and of the
    /// copied tiles, with the gathered matrix as given and transposed, overwriting and
    /// accumulating, in f32 on every kernel path and in f64, against the naive loop; and the
    /// same values on one and on several threads.
    #[test]
    fn gathered_products_of_every_shape_match_the_naive_loop() {
        let paths = available_paths();
        for m in [1, 5, 6, 7, 9, 13, 25] {
            for n in [1, 3, 7, 8, 9, 15, 16, 17, 24, 33, 48, 50, 64, 65, 97] {
                for k in [0, 1, 7, 40] {
                    // `a` is the transpose of a `k x m` row-major matrix, with padding.
                    let stride = m + 3;
                    let data = values(k * stride, 1);
                    let rows: Vec<usize> = (0..m).collect();
                    let cols: Vec<usize> = (0..k).map(|l| l * stride).collect();
                    let a: Vec<f64> = (0..m * k).map(|i| data[(i % k) * stride + i / k]).collect();
                    let b = values(k * n, 2);
                    let want = naive(&a, &b, m, k, n);
                    let tables = (&rows[..], &cols[..]);
                    for accumulate in [false, true] {
                        let offset = if accumulate { 1.0 } else { 0.0 };
                        let run = |path, threads| {
                            gathered::<f32>(path, &data, tables, &b, accumulate, threads)
                        };
                        let f64s = gathered::<f64>(Portable, &data, tables, &b, accumulate, 1);
                        let mut results = vec![(Portable, 1e-12, f64s.clone())];
                        results.extend(paths.iter().map(|&path| (path, 1e-5, run(path, 1))));
                        for (path, tolerance, got) in &results {
                            for (i, (&got, &want)) in got.iter().zip(&want).enumerate() {
                                let want = want + offset;
                                assert!(
                                    (got - want).abs() < tolerance * want.abs().max(1.0),
                                    "{path:?}, {m}x{k}x{n}: [{i}] {got} vs {want}"
                                );
                            }
                        }
                        for (path, _, one) in &results[1..] {
                            assert_eq!(one, &run(*path, 3), "{path:?}, {m}x{k}x{n}");
                        }
                        let two = gathered::<f64>(Portable, &data, tables, &b, accumulate, 2);
                        assert_eq!(f64s, two);
                    }
                    // The transpose: `k x m` gathered by swapped tables.
                    let b = values(m * n, 3);
                    let a_t: Vec<f64> = (0..k * m).map(|i| data[i / m * stride + i % m]).collect();
                    let want = naive(&a_t, &b, k, m, n);
                    let swapped = (&cols[..], &rows[..]);
                    for path in &paths {
                        let got = gathered::<f32>(*path, &data, swapped, &b, false, 1);
                        for (&got, &want) in got.iter().zip(&want) {
                            assert!(
                                (got - want).abs() < 1e-5 * want.abs().max(1.0),
                                "{path:?}, {k}x{m}x{n} transposed"
                            );
                        }
                    }
                    let got = gathered::<f64>(Portable, &data, swapped, &b, false, 1);
                    for (&got, &want) in got.iter().zip(&want) {
                        assert!((got - want).abs() < 1e-12, "{k}x{m}x{n} transposed");
                    }
                }
            }
        }
    }

    /// Long, wide and tall products on every kernel path: `b`'s panels copied out (many
    /// terms), the columns split among the threads (many columns), rows in several tiles,
    /// terms in several runs.
    #[test]
    fn long_and_wide_gathered_products_match_the_naive_loop() {
        let paths = available_paths();
        for (m, k, n) in [
            (7, 300, 40),
            (13, 3, 100),
            (5, 270, 70),
            (200, 300, 24),
            (9, 1100, 20),
            (20, 700, 200),
            (3, 260, 130),
        ] {
            let data = values(m * k, 4);
            let rows: Vec<usize> = (0..m).map(|i| i * k).collect();
            let cols: Vec<usize> = (0..k).collect();
            let b = values(k * n, 5);
            let want = naive(&data, &b, m, k, n);
            let tables = (&rows[..], &cols[..]);
            for &path in &paths {
                let one = gathered::<f32>(path, &data, tables, &b, false, 1);
                for (&got, &want) in one.iter().zip(&want) {
                    assert!(
                        (got - want).abs() < 1e-4 * want.abs().max(1.0),
                        "{path:?}, {m}x{k}x{n}"
                    );
                }
                for threads in [2, 3] {
                    let several = gathered::<f32>(path, &data, tables, &b, false, threads);
                    assert_eq!(one, several, "{path:?}, {m}x{k}x{n}, {threads} threads");
                }
            }
        }
    }

    /// Products whose rows' terms come in groups of four consecutive values (the channels of
    /// a cell, in taps with gaps between them), the grouped kernels' products on the AVX-512
    /// path (at most 32 columns): every width from 1 to 33, rows not a multiple of any
    /// block's, one group to several runs of terms, overwriting and accumulating, against
    /// the naive loop on every path; the same values on one and on three threads.
    #[test]
    fn products_of_terms_in_groups_of_four_match_the_naive_loop() {
        let paths = available_paths();
        for (k, channels) in [(4, 4), (8, 8), (36, 4), (72, 8), (216, 24), (520, 8)] {
            // Taps of `channels` consecutive values, 3 values apart; rows 5 values apart.
            let taps: Vec<usize> = (0..k)
                .map(|t| t / channels * (channels + 3) + t % channels)
                .collect();
            for m in [1, 3, 7, 10, 11, 23, 200] {
                let rows: Vec<usize> = (0..m).map(|i| 5 * i).collect();
                let len = rows[m - 1] + taps[k - 1] + 1;
                let data = values(len, 8);
                let a: Vec<f64> = rows
                    .iter()
                    .flat_map(|&r| taps.iter().map(move |&t| r + t))
                    .map(|at| data[at])
                    .collect();
                for n in (1..=17).chain([23, 24, 25, 31, 32, 33]) {
                    let b = values(k * n, 9);
                    let want = naive(&a, &b, m, k, n);
                    for &path in &paths {
                        for accumulate in [false, true] {
                            let tables = (&rows[..], &taps[..]);
                            let run = |threads| {
                                gathered::<f32>(path, &data, tables, &b, accumulate, threads)
                            };
                            let one = run(1);
                            let offset = if accumulate { 1.0 } else { 0.0 };
                            for (i, (&got, &want)) in one.iter().zip(&want).enumerate() {
                                let want = want + offset;
                                assert!(
                                    (got - want).abs() < 1e-4 * want.abs().max(1.0),
                                    "{path:?}, {m}x{k}x{n}: [{i}] {got} vs {want}"
                                );
                            }
                            assert_eq!(one, run(3), "{path:?}, {m}x{k}x{n}");
                        }
                    }
                }
            }
        }
    }

    /// `aᵀ · b` added to `dst` for gathered matrices whose columns come in runs (the patches
    /// of narrow layers, the AVX-512 path's transposed kernels where `b` has at most 32
    /// columns) and others, against the naive loop on every path, with the same values on
    /// one and three threads; on the AVX-512 path, the kernels that ran round otherwise
    /// than the product of `aᵀ` does somewhere.
    #[test]
    fn transposed_products_match_the_naive_loop() {
        let paths = available_paths();
        // Runs of 24 (3x3 over 8 channels), of 48, one run of 70, runs of 6 (not taken).
        let runs = |count: usize, len: usize, gap: usize| -> Vec<usize> {
            (0..count * len)
                .map(|j| j / len * (len + gap) + j % len)
                .collect()
        };
        for cols in [
            runs(3, 24, 5),
            runs(3, 48, 2),
            runs(1, 70, 0),
            runs(4, 6, 3),
        ] {
            let k = cols.len();
            for m in [1, 7, 300] {
                let rows: Vec<usize> = (0..m).map(|i| 3 * i).collect();
                let len = rows[m - 1] + cols[k - 1] + 1;
                let data = values(len, 10);
                let a: Vec<f64> = rows
                    .iter()
                    .flat_map(|&r| cols.iter().map(|&c| data[r + c]).collect::<Vec<_>>())
                    .collect();
                let a_t: Vec<f64> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect();
                for n in [1, 3, 4, 5, 8, 16, 24, 32, 33] {
                    let b = values(m * n, 11);
                    let want = naive(&a_t, &b, k, m, n);
                    let (data, b): (Vec<f32>, Vec<f32>) = (
                        data.iter().map(|&x| x as f32).collect(),
                        b.iter().map(|&x| x as f32).collect(),
                    );
                    // `1 + aᵀ · b` through the product of the transpose (`plain`) or the
                    // function under test, on `threads` threads.
                    let product = |path, plain: bool, threads| {
                        let mut dst = vec![1.0f32; k * n];
                        let (dst_view, a) = (
                            MatMut::row_major(&mut dst, k, n),
                            Gathered::new(&data, &rows, &cols),
                        );
                        let b = MatRef::row_major(&b, m, n);
                        if plain {
                            gathered_matmul(path, dst_view, true, a.t(), b, threads);
                        } else {
                            add_transposed_matmul(path, dst_view, a, b, threads);
                        }
                        dst
                    };
                    for &path in &paths {
                        let run = |threads| product(path, false, threads);
                        let one = run(1);
                        for (i, (&got, &want)) in one.iter().zip(&want).enumerate() {
                            let (got, want) = (f64::from(got), want + 1.0);
                            assert!(
                                (got - want).abs() < 1e-4 * want.abs().max(1.0),
                                "{path:?}, {k}x{m}x{n}: [{i}] {got} vs {want}"
                            );
                        }
                        assert_eq!(one, run(3), "{path:?}, {k}x{m}x{n}");
                        if path == KernelPath::Avx512 && n <= 32 && m == 300 {
                            let taken = narrow::Vectors::of(&cols).is_some_and(|v| v.pay_for(n));
                            assert_eq!(one != product(path, true, 1), taken, "{k}x{m}x{n}");
                        }
                    }
                }
            }
        }
    }

    /// Products into rows picked by a table, on every path and on one and two threads: the
    /// picked rows get the product (added or written), the others keep their values.
    #[test]
    fn products_into_picked_rows_leave_the_others() {
        for n in [70, 8] {
            picked_rows_case(n);
        }
    }

    /// [`products_into_picked_rows_leave_the_others`] for `n` columns (8: the grouped
    /// kernels on the AVX-512 path, the terms being consecutive values).
    fn picked_rows_case(n: usize) {
        let (m, k) = (9, 40);
        let data = values(m * k, 6);
        let rows: Vec<usize> = (0..m).map(|i| i * k).collect();
        let cols: Vec<usize> = (0..k).collect();
        let b = values(k * n, 7);
        let want = naive(&data, &b, m, k, n);
        let picked: Vec<usize> = (0..m).map(|i| 2 * i + 1).collect();
        let run = |path, accumulate, threads| {
            let data: Vec<f32> = data.iter().map(|&x| x as f32).collect();
            let b: Vec<f32> = b.iter().map(|&x| x as f32).collect();
            let mut dst = vec![1.0f32; (2 * m + 1) * n];
            gathered_matmul_rows(
                path,
                RowsMut::new(&mut dst, n, &picked),
                accumulate,
                Gathered::new(&data, &rows, &cols),
                MatRef::row_major(&b, k, n),
                threads,
            );
            dst
        };
        for path in available_paths() {
            for accumulate in [false, true] {
                let got = run(path, accumulate, 1);
                for (row, values) in got.chunks_exact(n).enumerate() {
                    for (j, &v) in values.iter().enumerate() {
                        let want = match picked.iter().position(|&p| p == row) {
                            Some(i) => want[i * n + j] + if accumulate { 1.0 } else { 0.0 },
                            None => 1.0,
                        };
                        let close = (f64::from(v) - want).abs() < 1e-4 * want.abs().max(1.0);
                        assert!(close, "{path:?}: [{row}, {j}] {v} vs {want}");
                    }
                }
                assert_eq!(got, run(path, accumulate, 2), "{path:?}");
            }
        }
    }

    #[test]
    fn row_tables_must_increase() {
        let unordered = std::panic::catch_unwind(|| {
            RowsMut::new(&mut [0.0f32; 8], 2, &[1, 0]);
        });
        assert!(unordered.is_err());
    }

    #[test]
    fn gathered_matrices_check_their_offsets() {
        let data = [0.0f64; 10];
        let a = Gathered::new(&data, &[0, 4], &[0, 5]);
        assert_eq!((a.t().rows, a.t().cols), (&[0, 5][..], &[0, 4][..]));
        let outside = std::panic::catch_unwind(|| Gathered::new(&data, &[0, 5], &[0, 5]));
        assert!(outside.is_err());
    }

    #[test]
    #[should_panic(expected = "matmul of a 2x3 by a 2x3 matrix")]
    fn mismatched_shapes_panic() {
        let x = [0.0f32; 6];
        let mut out = [0.0f32; 4];
        gathered_matmul(
            KernelPath::Portable,
            MatMut::row_major(&mut out, 2, 2),
            false,
            Gathered::new(&x, &[0, 3], &[0, 1, 2]),
            MatRef::row_major(&x, 2, 3),
            1,
        );
    }
}
