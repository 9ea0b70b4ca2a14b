//! The two products of a training step that touch the big expert weight
//! matrices `W` (R × C, row-major) themselves:
//!
//! * forward, `Z = X·Wᵀ` (N × R): dot products of input rows with weight rows;
//! * backward into the layer input, `dX = dZ·W` (N × C): sums of weight rows.
//!
//! A general GEMM (`matrixmultiply`) first copies `W` into its own panel
//! layout on every call — 22 MB read and written per product, which profiled
//! as a third of a paper-sized training step. These kernels read `W` in
//! place, one block of rows at a time, and run every character of the
//! thread's share over that block while it is in L1, so `W` streams from
//! memory exactly once per product. Without AVX2/FMA they fall back to the
//! general GEMM.

use crate::gemm::{M, gemm};

/// `z[n·R + r] = dot(x[n], w[r])`.
pub(crate) fn forward(w: &[f32], rows: usize, cols: usize, x: &[f32], n: usize, z: &mut [f32]) {
    assert!(w.len() >= rows * cols && x.len() >= n * cols && z.len() >= n * rows);
    #[cfg(target_arch = "x86_64")]
    if x86::available() {
        // SAFETY: features detected, sizes asserted above.
        unsafe { x86::forward(w.as_ptr(), rows, cols, x.as_ptr(), n, z.as_mut_ptr()) };
        return;
    }
    gemm(M::new(x, n, cols), M::new(w, rows, cols).t(), 0.0, z);
}

/// `dx[n·C + c] = Σ_r dz[n·R + r]·w[r·C + c]`.
pub(crate) fn backward_input(w: &[f32], rows: usize, cols: usize, dz: &[f32], n: usize, dx: &mut [f32]) {
    assert!(w.len() >= rows * cols && dz.len() >= n * rows && dx.len() >= n * cols);
    #[cfg(target_arch = "x86_64")]
    if x86::available() {
        // SAFETY: features detected, sizes asserted above.
        unsafe { x86::backward_input(w.as_ptr(), rows, cols, dz.as_ptr(), n, dx.as_mut_ptr()) };
        return;
    }
    gemm(M::new(dz, n, rows), M::new(w, rows, cols), 0.0, dx);
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    pub(super) fn available() -> bool {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn hsum(v: __m256) -> f32 {
        let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_shuffle_ps::<0b01>(s, s));
        _mm_cvtss_f32(s)
    }

    /// # Safety
    /// AVX2/FMA available; `w` R×C, `x` N×C, `z` N×R valid.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn forward(w: *const f32, rows: usize, cols: usize, x: *const f32, n: usize, z: *mut f32) {
        unsafe {
            let mut r = 0;
            while r < rows {
                let rr = (rows - r).min(2);
                let mut c = 0;
                while c < n {
                    let cc = (n - c).min(4);
                    let (wr, xc, zc) = (w.add(r * cols), x.add(c * cols), z.add(c * rows + r));
                    match (cc, rr) {
                        (4, 2) => dots::<4, 2>(wr, cols, xc, zc, rows),
                        (3, 2) => dots::<3, 2>(wr, cols, xc, zc, rows),
                        (2, 2) => dots::<2, 2>(wr, cols, xc, zc, rows),
                        (1, 2) => dots::<1, 2>(wr, cols, xc, zc, rows),
                        (4, _) => dots::<4, 1>(wr, cols, xc, zc, rows),
                        (3, _) => dots::<3, 1>(wr, cols, xc, zc, rows),
                        (2, _) => dots::<2, 1>(wr, cols, xc, zc, rows),
                        _ => dots::<1, 1>(wr, cols, xc, zc, rows),
                    }
                    c += cc;
                }
                r += rr;
            }
        }
    }

    /// C inputs × R weight rows of dot products (8 accumulators at most, so
    /// inputs, weights and sums fit the 16 ymm registers).
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dots<const C: usize, const R: usize>(
        w: *const f32,
        cols: usize,
        x: *const f32,
        z: *mut f32,
        z_stride: usize,
    ) {
        unsafe {
            let mut acc = [[_mm256_setzero_ps(); R]; C];
            let body = cols & !7;
            let mut k = 0;
            while k < body {
                let mut wv = [_mm256_setzero_ps(); R];
                for (r, v) in wv.iter_mut().enumerate() {
                    *v = _mm256_loadu_ps(w.add(r * cols + k));
                }
                for (c, acc_c) in acc.iter_mut().enumerate() {
                    let xv = _mm256_loadu_ps(x.add(c * cols + k));
                    for (a, &wr) in acc_c.iter_mut().zip(&wv) {
                        *a = _mm256_fmadd_ps(xv, wr, *a);
                    }
                }
                k += 8;
            }
            for (c, acc_c) in acc.iter().enumerate() {
                for (r, &a) in acc_c.iter().enumerate() {
                    let mut s = hsum(a);
                    for t in body..cols {
                        s += *x.add(c * cols + t) * *w.add(r * cols + t);
                    }
                    *z.add(c * z_stride + r) = s;
                }
            }
        }
    }

    /// # Safety
    /// AVX2/FMA available; `w` R×C, `dz` N×R, `dx` N×C valid.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn backward_input(
        w: *const f32,
        rows: usize,
        cols: usize,
        dz: *const f32,
        n: usize,
        dx: *mut f32,
    ) {
        const RB: usize = 8;
        unsafe {
            std::ptr::write_bytes(dx, 0, n * cols);
            let body = cols & !7;
            let mut r = 0;
            while r < rows {
                let rr = (rows - r).min(RB);
                let wr = w.add(r * cols);
                for c in 0..n {
                    let dzc = dz.add(c * rows + r);
                    let dxc = dx.add(c * cols);
                    if rr == RB {
                        let mut a = [_mm256_setzero_ps(); RB];
                        for (j, v) in a.iter_mut().enumerate() {
                            *v = _mm256_set1_ps(*dzc.add(j));
                        }
                        let mut k = 0;
                        while k < body {
                            let mut s = _mm256_loadu_ps(dxc.add(k));
                            for (j, &aj) in a.iter().enumerate() {
                                s = _mm256_fmadd_ps(aj, _mm256_loadu_ps(wr.add(j * cols + k)), s);
                            }
                            _mm256_storeu_ps(dxc.add(k), s);
                            k += 8;
                        }
                        for t in body..cols {
                            let mut s = *dxc.add(t);
                            for j in 0..RB {
                                s += *dzc.add(j) * *wr.add(j * cols + t);
                            }
                            *dxc.add(t) = s;
                        }
                    } else {
                        for j in 0..rr {
                            let aj = *dzc.add(j);
                            for t in 0..cols {
                                *dxc.add(t) += aj * *wr.add(j * cols + t);
                            }
                        }
                    }
                }
                r += rr;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_match_the_general_product() {
        for &(rows, cols, n) in &[(1, 1, 1), (9, 13, 5), (17, 24, 3), (4, 480, 7), (33, 31, 16)] {
            let w: Vec<f32> = (0..rows * cols).map(|i| ((i * 31 % 97) as f32 - 48.0) / 48.0).collect();
            let x: Vec<f32> = (0..n * cols).map(|i| ((i * 17 % 89) as f32 - 44.0) / 44.0).collect();
            let dz: Vec<f32> = (0..n * rows).map(|i| ((i * 13 % 83) as f32 - 41.0) / 41.0).collect();
            let (mut z, mut z_ref) = (vec![f32::NAN; n * rows], vec![0.0; n * rows]);
            forward(&w, rows, cols, &x, n, &mut z);
            gemm(M::new(&x, n, cols), M::new(&w, rows, cols).t(), 0.0, &mut z_ref);
            let (mut dx, mut dx_ref) = (vec![f32::NAN; n * cols], vec![0.0; n * cols]);
            backward_input(&w, rows, cols, &dz, n, &mut dx);
            gemm(M::new(&dz, n, rows), M::new(&w, rows, cols), 0.0, &mut dx_ref);
            for (a, b) in z.iter().zip(&z_ref).chain(dx.iter().zip(&dx_ref)) {
                assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()), "{rows}x{cols}x{n}: {a} vs {b}");
            }
        }
    }
}
