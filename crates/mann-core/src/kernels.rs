//! The one hot loop of the runtime: `z[c][r] = dot(x[c], w[r])` for a weight
//! matrix `w` (rows × cols) and a batch of input vectors `x`. Every layer of
//! the gating and motion prediction networks reduces to it.
//!
//! Weights are packed once, at load time, into panels of 4 rows interleaved
//! in chunks of 8 columns (zero-padded to whole panels and chunks). A step
//! then reads the weights as one sequential stream, which the hardware
//! prefetcher follows at full bandwidth; row-major rows of 480 floats are too
//! short for that (measured: 2.5× slower for one character). Half-precision
//! weights are widened in registers, so they cost half the memory traffic and
//! no extra pass.
//!
//! On x86-64 with AVX2/FMA/F16C (detected at run time) the kernels use those
//! instructions; elsewhere a portable loop over the same layout.

use half::f16;

/// Rows per panel and columns per chunk of the packed layout.
pub(crate) const PANEL: usize = 4;
pub(crate) const CHUNK: usize = 8;

#[derive(Debug, Clone)]
enum Store {
    F32(Vec<f32>),
    F16(Vec<f16>),
}

/// A weight matrix in the packed panel layout, in f32 or f16.
#[derive(Debug, Clone)]
pub(crate) struct PackedMatrix {
    rows: usize,
    cols: usize,
    data: Store,
}

/// `n` rounded up to a multiple of `m`.
pub(crate) fn round_up(n: usize, m: usize) -> usize {
    n.div_ceil(m) * m
}

impl PackedMatrix {
    /// Packs a row-major `rows × cols` matrix.
    pub(crate) fn pack(w: &[f32], rows: usize, cols: usize, half: bool) -> Self {
        assert_eq!(w.len(), rows * cols, "matrix size");
        let (rp, cp) = (round_up(rows, PANEL), round_up(cols, CHUNK));
        let mut packed = vec![0.0f32; rp * cp];
        for r in 0..rows {
            let (panel, lane_row) = (r / PANEL, r % PANEL);
            for k in 0..cols {
                let (chunk, lane) = (k / CHUNK, k % CHUNK);
                packed[((panel * (cp / CHUNK) + chunk) * PANEL + lane_row) * CHUNK + lane] = w[r * cols + k];
            }
        }
        let data =
            if half { Store::F16(packed.iter().map(|&v| f16::from_f32(v)).collect()) } else { Store::F32(packed) };
        Self { rows, cols, data }
    }

    /// Rows rounded up to whole panels: the minimum output stride.
    pub(crate) fn padded_rows(&self) -> usize {
        round_up(self.rows, PANEL)
    }
    /// Columns rounded up to whole chunks: the input stride, whose padding
    /// the caller keeps at zero.
    pub(crate) fn padded_cols(&self) -> usize {
        round_up(self.cols, CHUNK)
    }
    pub(crate) fn bytes(&self) -> usize {
        match &self.data {
            Store::F32(v) => v.len() * 4,
            Store::F16(v) => v.len() * 2,
        }
    }

    /// `z[c * z_stride + r] = dot(x[c * padded_cols ..][..cols], w[r])` for
    /// `chars` inputs, for every padded row (padding rows give zero).
    pub(crate) fn multiply(&self, x: &[f32], chars: usize, z: &mut [f32], z_stride: usize) {
        let (rp, cp) = (self.padded_rows(), self.padded_cols());
        assert!(x.len() >= chars * cp, "input buffer too small");
        assert!(z_stride >= rp && z.len() >= (chars.max(1) - 1) * z_stride + rp, "output buffer too small");
        #[cfg(target_arch = "x86_64")]
        if x86::available() {
            // SAFETY: the features were detected and the buffer sizes checked above.
            unsafe {
                match &self.data {
                    Store::F32(w) => {
                        x86::multiply::<false>(w.as_ptr().cast(), rp, cp, x.as_ptr(), chars, z.as_mut_ptr(), z_stride)
                    }
                    Store::F16(w) => {
                        x86::multiply::<true>(w.as_ptr().cast(), rp, cp, x.as_ptr(), chars, z.as_mut_ptr(), z_stride)
                    }
                }
            }
            return;
        }
        match &self.data {
            Store::F32(w) => portable::multiply(w, |v| v, rp, cp, x, chars, z, z_stride),
            Store::F16(w) => portable::multiply(w, f16::to_f32, rp, cp, x, chars, z, z_stride),
        }
    }
}

/// Which kernels are in use on this machine (for reports).
pub fn simd_kernel_name() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if x86::available() {
        return "avx2+fma+f16c";
    }
    "portable"
}

/// Sums `v`, reading it once at full speed: the memory-streaming floor that
/// the single-character evaluation is compared with.
pub fn stream_sum(v: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if x86::available() {
        // SAFETY: features detected above.
        return unsafe { x86::stream_sum(v) };
    }
    v.chunks(CHUNK).map(|c| c.iter().sum::<f32>()).sum()
}

mod portable {
    use super::{CHUNK, PANEL};

    #[allow(clippy::too_many_arguments)]
    pub(super) fn multiply<T: Copy>(
        w: &[T],
        widen: impl Fn(T) -> f32,
        rp: usize,
        cp: usize,
        x: &[f32],
        chars: usize,
        z: &mut [f32],
        z_stride: usize,
    ) {
        let chunks = cp / CHUNK;
        for c in 0..chars {
            let xc = &x[c * cp..(c + 1) * cp];
            for p in 0..rp / PANEL {
                // Lane-wise accumulators: independent sums the compiler can vectorise.
                let mut acc = [[0.0f32; CHUNK]; PANEL];
                for j in 0..chunks {
                    let block = &w[(p * chunks + j) * PANEL * CHUNK..][..PANEL * CHUNK];
                    let xv = &xc[j * CHUNK..(j + 1) * CHUNK];
                    for (r, acc_r) in acc.iter_mut().enumerate() {
                        for l in 0..CHUNK {
                            acc_r[l] += xv[l] * widen(block[r * CHUNK + l]);
                        }
                    }
                }
                for (r, acc_r) in acc.iter().enumerate() {
                    z[c * z_stride + p * PANEL + r] = acc_r.iter().sum();
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{CHUNK, PANEL};
    use std::arch::x86_64::*;

    pub(super) fn available() -> bool {
        std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma")
            && std::is_x86_feature_detected!("f16c")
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

    /// One character streams the weights panel by panel; a batch takes 3
    /// characters per panel pass (12 accumulators + 3 inputs + 1 weight
    /// register = the 16 ymm registers), bound by FMA throughput rather than
    /// by loads.
    ///
    /// # Safety
    /// AVX2/FMA/F16C available; `w` holds `rp × cp` packed values, `x`
    /// `chars × cp`, `z` `(chars − 1) × z_stride + rp`.
    #[target_feature(enable = "avx2,fma,f16c")]
    pub(super) unsafe fn multiply<const F16: bool>(
        w: *const u8,
        rp: usize,
        cp: usize,
        x: *const f32,
        chars: usize,
        z: *mut f32,
        z_stride: usize,
    ) {
        let esize = if F16 { 2 } else { 4 };
        let panel_bytes = PANEL * cp * esize;
        // A batch over f16 weights widens each panel once into this tile and
        // reuses it for every character block, instead of once per block.
        const TILE: usize = PANEL * 1024;
        let mut tile = [0.0f32; TILE];
        let widen_panel = F16 && chars > 3 && PANEL * cp <= TILE;
        unsafe {
            for p in 0..rp / PANEL {
                let mut wp = w.add(p * panel_bytes);
                if widen_panel {
                    let src = wp.cast::<u16>();
                    for i in (0..PANEL * cp).step_by(CHUNK) {
                        _mm256_storeu_ps(tile.as_mut_ptr().add(i), _mm256_cvtph_ps(_mm_loadu_si128(src.add(i).cast())));
                    }
                    wp = tile.as_ptr().cast();
                }
                let mut c = 0;
                while c < chars {
                    let cc = (chars - c).min(3);
                    let (xc, zc) = (x.add(c * cp), z.add(c * z_stride + p * PANEL));
                    match (cc, F16 && !widen_panel) {
                        (3, true) => panel::<3, true>(wp, cp, xc, zc, z_stride),
                        (2, true) => panel::<2, true>(wp, cp, xc, zc, z_stride),
                        (_, true) => panel::<1, true>(wp, cp, xc, zc, z_stride),
                        (3, false) => panel::<3, false>(wp, cp, xc, zc, z_stride),
                        (2, false) => panel::<2, false>(wp, cp, xc, zc, z_stride),
                        (_, false) => panel::<1, false>(wp, cp, xc, zc, z_stride),
                    }
                    c += cc;
                }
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
    #[target_feature(enable = "avx2,fma,f16c")]
    fn hsum(v: __m256) -> f32 {
        let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_shuffle_ps::<0b01>(s, s));
        _mm_cvtss_f32(s)
    }

    /// C characters × one panel of 4 rows over all column chunks.
    // The accumulators are indexed [character][row] from two loops; iterators would hide that layout.
    #[allow(clippy::needless_range_loop)]
    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    unsafe fn panel<const C: usize, const F16: bool>(
        w: *const u8,
        cp: usize,
        x: *const f32,
        z: *mut f32,
        z_stride: usize,
    ) {
        unsafe {
            let mut acc = [[_mm256_setzero_ps(); PANEL]; C];
            for j in 0..cp / CHUNK {
                let mut xv = [_mm256_setzero_ps(); C];
                for (c, v) in xv.iter_mut().enumerate() {
                    *v = _mm256_loadu_ps(x.add(c * cp + j * CHUNK));
                }
                for r in 0..PANEL {
                    let wv = load8::<F16>(w, (j * PANEL + r) * CHUNK);
                    for c in 0..C {
                        acc[c][r] = _mm256_fmadd_ps(xv[c], wv, acc[c][r]);
                    }
                }
            }
            for (c, acc_c) in acc.iter().enumerate() {
                for (r, &a) in acc_c.iter().enumerate() {
                    *z.add(c * z_stride + r) = hsum(a);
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

    fn check(half: bool, force_portable: bool) {
        // Sizes that exercise padding of rows, columns and the character blocks.
        for &(rows, cols, chars) in &[(1, 1, 1), (7, 13, 1), (9, 19, 5), (5, 32, 7), (16, 480, 4), (3, 9, 2)] {
            let w: Vec<f32> = (0..rows * cols).map(|i| ((i * 37 % 101) as f32 - 50.0) / 50.0).collect();
            let x: Vec<f32> = (0..chars * cols).map(|i| ((i * 53 % 97) as f32 - 48.0) / 48.0).collect();
            let m = PackedMatrix::pack(&w, rows, cols, half);
            let wr: Vec<f32> = w.iter().map(|&v| if half { f16::from_f32(v).to_f32() } else { v }).collect();
            let expected = reference(&wr, rows, cols, &x, chars);
            let cp = m.padded_cols();
            let mut xp = vec![0.0; chars * cp];
            for c in 0..chars {
                xp[c * cp..c * cp + cols].copy_from_slice(&x[c * cols..(c + 1) * cols]);
            }
            let stride = m.padded_rows() + 3;
            let mut z = vec![f32::NAN; chars * stride];
            if force_portable {
                match &m.data {
                    Store::F32(wp) => portable::multiply(wp, |v| v, m.padded_rows(), cp, &xp, chars, &mut z, stride),
                    Store::F16(wp) => {
                        portable::multiply(wp, f16::to_f32, m.padded_rows(), cp, &xp, chars, &mut z, stride)
                    }
                }
            } else {
                m.multiply(&xp, chars, &mut z, stride);
            }
            for c in 0..chars {
                for r in 0..rows {
                    let (a, b) = (z[c * stride + r], expected[c * rows + r]);
                    assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()), "{rows}x{cols}x{chars} half={half}: {a} vs {b}");
                }
                for r in rows..m.padded_rows() {
                    assert_eq!(z[c * stride + r], 0.0, "padding row {r} must be zero");
                }
            }
        }
    }

    #[test]
    fn packed_kernels_match_reference_for_awkward_sizes() {
        check(false, false);
        check(true, false);
    }

    #[test]
    fn portable_kernels_match_reference() {
        check(false, true);
        check(true, true);
    }

    #[test]
    fn stream_sum_adds_everything() {
        let v: Vec<f32> = (0..1003).map(|i| i as f32).collect();
        assert_eq!(stream_sum(&v), (0..1003).sum::<i32>() as f32);
    }
}
