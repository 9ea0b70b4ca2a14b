//! The one hot loop of the runtime: `z[c·rows + r] = dot(x[c], w[r])` for a
//! row-major weight matrix `w` (rows × cols) and a batch of row-major input
//! vectors `x` (chars × cols). Every layer of both formulations reduces to it.
//!
//! On x86-64 with AVX2/FMA/F16C (checked at run time) the kernel keeps a
//! block of accumulators in registers and streams each weight row once per
//! block of characters; half-precision weights are widened in registers, so
//! they cost half the memory traffic and no extra pass. Elsewhere a portable
//! loop with eight lanes lets the compiler vectorise.

use half::f16;

/// A borrowed weight matrix in its storage precision.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Weights<'a> {
    F32(&'a [f32]),
    F16(&'a [f16]),
}

impl Weights<'_> {
    pub(crate) fn len(&self) -> usize {
        match self {
            Weights::F32(w) => w.len(),
            Weights::F16(w) => w.len(),
        }
    }
}

/// `z[c * rows + r] = dot(x[c * cols..][..cols], w[r * cols..][..cols])`.
pub(crate) fn gemm_nt(w: Weights<'_>, rows: usize, cols: usize, x: &[f32], chars: usize, z: &mut [f32]) {
    assert!(w.len() >= rows * cols, "weight matrix too small");
    assert!(x.len() >= chars * cols, "input too small");
    assert!(z.len() >= chars * rows, "output too small");
    #[cfg(target_arch = "x86_64")]
    if x86::available() {
        // SAFETY: the features were detected above and the slice lengths checked.
        unsafe { x86::gemm_nt(w, rows, cols, x, chars, z) };
        return;
    }
    portable::gemm_nt(w, rows, cols, x, chars, z);
}

/// Whether the SIMD kernels are in use on this machine (for reports).
pub fn simd_kernel_name() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if x86::available() {
        return "avx2+fma+f16c";
    }
    "portable"
}

mod portable {
    use super::Weights;

    pub(super) fn gemm_nt(w: Weights<'_>, rows: usize, cols: usize, x: &[f32], chars: usize, z: &mut [f32]) {
        for r in 0..rows {
            for c in 0..chars {
                let xv = &x[c * cols..(c + 1) * cols];
                z[c * rows + r] = match w {
                    Weights::F32(w) => dot(xv, &w[r * cols..(r + 1) * cols], |v| v),
                    Weights::F16(w) => dot(xv, &w[r * cols..(r + 1) * cols], |v| v.to_f32()),
                };
            }
        }
    }

    fn dot<T: Copy>(x: &[f32], w: &[T], widen: impl Fn(T) -> f32) -> f32 {
        // Eight independent lanes: the compiler vectorises these without
        // having to reassociate a single running sum.
        let mut acc = [0.0f32; 8];
        let (xb, xt) = x.split_at(x.len() / 8 * 8);
        let (wb, wt) = w.split_at(xb.len());
        for (xc, wc) in xb.chunks_exact(8).zip(wb.chunks_exact(8)) {
            for l in 0..8 {
                acc[l] += xc[l] * widen(wc[l]);
            }
        }
        let mut sum: f32 = acc.iter().sum();
        for (a, &b) in xt.iter().zip(wt) {
            sum += a * widen(b);
        }
        sum
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Weights;
    use std::arch::x86_64::*;

    pub(super) fn available() -> bool {
        std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma")
            && std::is_x86_feature_detected!("f16c")
    }

    /// # Safety
    /// AVX2, FMA and F16C must be available and the slices large enough.
    #[target_feature(enable = "avx2,fma,f16c")]
    pub(super) unsafe fn gemm_nt(w: Weights<'_>, rows: usize, cols: usize, x: &[f32], chars: usize, z: &mut [f32]) {
        unsafe {
            match w {
                Weights::F32(w) => run::<false>(w.as_ptr().cast(), rows, cols, x.as_ptr(), chars, z.as_mut_ptr()),
                Weights::F16(w) => run::<true>(w.as_ptr().cast(), rows, cols, x.as_ptr(), chars, z.as_mut_ptr()),
            }
        }
    }

    /// # Safety
    /// AVX2 must be available.
    #[target_feature(enable = "avx2,fma,f16c")]
    pub(super) unsafe fn stream_sum(v: &[f32]) -> f32 {
        let mut acc = [_mm256_setzero_ps(); 4];
        let chunks = v.chunks_exact(32);
        let tail: f32 = chunks.remainder().iter().sum();
        for c in chunks {
            for (j, a) in acc.iter_mut().enumerate() {
                // SAFETY: each chunk holds 32 values.
                *a = _mm256_add_ps(*a, unsafe { _mm256_loadu_ps(c.as_ptr().add(8 * j)) });
            }
        }
        hsum(_mm256_add_ps(_mm256_add_ps(acc[0], acc[1]), _mm256_add_ps(acc[2], acc[3]))) + tail
    }

    /// Tiles the product into register blocks. One character (the per-frame
    /// case) is a pure weight stream, 4 rows at a time; a batch uses blocks of
    /// 4 characters × 2 rows, which is bound by FMA throughput rather than
    /// loads and fits the 16 ymm registers without spilling.
    #[target_feature(enable = "avx2,fma,f16c")]
    unsafe fn run<const F16: bool>(w: *const u8, rows: usize, cols: usize, x: *const f32, chars: usize, z: *mut f32) {
        let esize = if F16 { 2 } else { 4 };
        unsafe {
            if chars == 1 {
                let mut r = 0;
                while r + 4 <= rows {
                    block::<1, 4, F16>(w.add(r * cols * esize), cols, x, z.add(r), rows);
                    r += 4;
                }
                while r < rows {
                    block::<1, 1, F16>(w.add(r * cols * esize), cols, x, z.add(r), rows);
                    r += 1;
                }
                return;
            }
            let mut r = 0;
            while r < rows {
                let rr = (rows - r).min(2);
                let wr = w.add(r * cols * esize);
                let mut c = 0;
                while c < chars {
                    let cc = (chars - c).min(4);
                    let xc = x.add(c * cols);
                    let zc = z.add(c * rows + r);
                    match (cc, rr) {
                        (4, 2) => block::<4, 2, F16>(wr, cols, xc, zc, rows),
                        (3, 2) => block::<3, 2, F16>(wr, cols, xc, zc, rows),
                        (2, 2) => block::<2, 2, F16>(wr, cols, xc, zc, rows),
                        (1, 2) => block::<1, 2, F16>(wr, cols, xc, zc, rows),
                        (4, _) => block::<4, 1, F16>(wr, cols, xc, zc, rows),
                        (3, _) => block::<3, 1, F16>(wr, cols, xc, zc, rows),
                        (2, _) => block::<2, 1, F16>(wr, cols, xc, zc, rows),
                        _ => block::<1, 1, F16>(wr, cols, xc, zc, rows),
                    }
                    c += cc;
                }
                r += rr;
            }
        }
    }

    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    unsafe fn load8<const F16: bool>(w: *const u8, index: usize) -> __m256 {
        unsafe {
            if F16 {
                _mm256_cvtph_ps(_mm_loadu_si128(w.cast::<u16>().add(index).cast()))
            } else {
                _mm256_loadu_ps(w.cast::<f32>().add(index))
            }
        }
    }

    #[inline]
    unsafe fn load1<const F16: bool>(w: *const u8, index: usize) -> f32 {
        unsafe {
            if F16 { half::f16::from_bits(*w.cast::<u16>().add(index)).to_f32() } else { *w.cast::<f32>().add(index) }
        }
    }

    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    fn hsum(v: __m256) -> f32 {
        let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_shuffle_ps::<0b01>(s, s));
        _mm_cvtss_f32(s)
    }

    /// C characters × R weight rows; `z` points at (char 0, row 0) of the
    /// block and advances by `z_stride` per character.
    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    unsafe fn block<const C: usize, const R: usize, const F16: bool>(
        w: *const u8,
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
                    *v = load8::<F16>(w, r * cols + k);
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
                        s += *x.add(c * cols + t) * load1::<F16>(w, r * cols + t);
                    }
                    *z.add(c * z_stride + r) = s;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(w: &[f32], rows: usize, cols: usize, x: &[f32], chars: usize) -> Vec<f32> {
        let mut z = vec![0.0; rows * chars];
        for c in 0..chars {
            for r in 0..rows {
                z[c * rows + r] =
                    (0..cols).map(|k| x[c * cols + k] as f64 * w[r * cols + k] as f64).sum::<f64>() as f32;
            }
        }
        z
    }

    #[test]
    fn kernels_match_reference_for_awkward_sizes() {
        // Sizes that exercise every remainder path (rows, chars, cols tails).
        for &(rows, cols, chars) in &[(1, 1, 1), (7, 13, 1), (9, 19, 5), (5, 32, 7), (16, 480, 4), (3, 9, 2)] {
            let w: Vec<f32> = (0..rows * cols).map(|i| ((i * 37 % 101) as f32 - 50.0) / 50.0).collect();
            let x: Vec<f32> = (0..chars * cols).map(|i| ((i * 53 % 97) as f32 - 48.0) / 48.0).collect();
            let expected = reference(&w, rows, cols, &x, chars);
            let mut z = vec![f32::NAN; rows * chars];
            gemm_nt(Weights::F32(&w), rows, cols, &x, chars, &mut z);
            for (a, b) in z.iter().zip(&expected) {
                assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()), "{rows}x{cols}x{chars}: {a} vs {b}");
            }
            let wh: Vec<f16> = w.iter().map(|&v| f16::from_f32(v)).collect();
            let wr: Vec<f32> = wh.iter().map(|v| v.to_f32()).collect();
            let expected = reference(&wr, rows, cols, &x, chars);
            gemm_nt(Weights::F16(&wh), rows, cols, &x, chars, &mut z);
            for (a, b) in z.iter().zip(&expected) {
                assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()), "f16 {rows}x{cols}x{chars}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn portable_path_matches_simd_path() {
        let (rows, cols, chars) = (11, 37, 6);
        let w: Vec<f32> = (0..rows * cols).map(|i| (i as f32 * 0.37).sin()).collect();
        let x: Vec<f32> = (0..chars * cols).map(|i| (i as f32 * 0.11).cos()).collect();
        let mut a = vec![0.0; rows * chars];
        let mut b = vec![0.0; rows * chars];
        gemm_nt(Weights::F32(&w), rows, cols, &x, chars, &mut a);
        portable::gemm_nt(Weights::F32(&w), rows, cols, &x, chars, &mut b);
        for (p, q) in a.iter().zip(&b) {
            assert!((p - q).abs() < 1e-4, "{p} vs {q}");
        }
    }
}

/// Sums `v`, reading it once at full speed: the memory-streaming floor that
/// the single-character evaluation is compared with.
pub fn stream_sum(v: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if x86::available() {
        // SAFETY: features detected above.
        return unsafe { x86::stream_sum(v) };
    }
    v.chunks(8).map(|c| c.iter().sum::<f32>()).sum()
}
