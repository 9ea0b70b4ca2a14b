//! Row-major matrix products on top of `matrixmultiply` (SIMD, threaded).

/// A row-major matrix view, optionally read transposed.
#[derive(Clone, Copy)]
pub(crate) struct M<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub transposed: bool,
}

impl<'a> M<'a> {
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> Self {
        debug_assert!(data.len() >= rows * cols);
        Self { data, rows, cols, transposed: false }
    }
    pub fn t(self) -> Self {
        Self { transposed: !self.transposed, ..self }
    }
    /// (rows, cols, row stride, col stride) as read.
    fn layout(&self) -> (usize, usize, isize, isize) {
        if self.transposed {
            (self.cols, self.rows, 1, self.cols as isize)
        } else {
            (self.rows, self.cols, self.cols as isize, 1)
        }
    }
}

/// `c = a·b + beta·c`, `c` row-major `a.rows × b.cols` (as read).
pub(crate) fn gemm(a: M<'_>, b: M<'_>, beta: f32, c: &mut [f32]) {
    let (m, k, rsa, csa) = a.layout();
    let (k2, n, rsb, csb) = b.layout();
    assert_eq!(k, k2, "inner dimensions");
    assert!(c.len() >= m * n, "output size");
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: the views' lengths cover the strided extents (asserted in `M::new`
    // and above), and `c` does not alias `a` or `b` (distinct borrows).
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.data.as_ptr(),
            rsa,
            csa,
            b.data.as_ptr(),
            rsb,
            csb,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_with_transposes_match_loops() {
        let a: Vec<f32> = (0..6).map(|v| v as f32).collect(); // 2×3
        let b: Vec<f32> = (0..12).map(|v| v as f32 * 0.5).collect(); // 3×4
        let mut c = vec![1.0; 8];
        gemm(M::new(&a, 2, 3), M::new(&b, 3, 4), 1.0, &mut c);
        for i in 0..2 {
            for j in 0..4 {
                let want: f32 = 1.0 + (0..3).map(|k| a[i * 3 + k] * b[k * 4 + j]).sum::<f32>();
                assert_eq!(c[i * 4 + j], want);
            }
        }
        // aᵀ·a (3×3)
        let mut d = vec![0.0; 9];
        gemm(M::new(&a, 2, 3).t(), M::new(&a, 2, 3), 0.0, &mut d);
        for i in 0..3 {
            for j in 0..3 {
                assert_eq!(d[i * 3 + j], a[i] * a[j] + a[3 + i] * a[3 + j]);
            }
        }
    }
}
