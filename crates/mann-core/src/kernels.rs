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
//! On x86-64 with AVX2/FMA/F16C (detected at run time, [`crate::cpu`]) the
//! kernels use those instructions, batches AVX-512F where the CPU has it;
//! on `wasm32` built with `simd128`, 128-bit lanes (module `simd128`);
//! elsewhere a portable loop over the same layout. The AVX-512 code is all
//! in `x86::avx512`, reached only after [`Kernel::Avx512`] is available.

use half::f16;

/// Rows per panel and columns per chunk of the packed layout.
pub(crate) const PANEL: usize = 4;
pub(crate) const CHUNK: usize = 8;

/// One 64-byte cache line of `N` values of `T`.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Line<T, const N: usize>([T; N]);

/// A buffer whose first value starts a cache line, so that the kernels'
/// 512-bit loads of whole lines never straddle two (split loads; aligning
/// made the AVX-512 kernel about 7 % faster in cache, and `Vec<f32>`
/// promises only 4-byte alignment).
#[derive(Debug, Clone)]
pub(crate) struct Aligned<T, const N: usize> {
    lines: Vec<Line<T, N>>,
    len: usize,
}

/// f32 values on cache-line boundaries.
pub(crate) type AlignedF32 = Aligned<f32, 16>;

impl<T: Copy + Default, const N: usize> Aligned<T, N> {
    pub(crate) fn zeros(len: usize) -> Self {
        const { assert!(std::mem::size_of::<Line<T, N>>() == N * std::mem::size_of::<T>()) };
        Self { lines: vec![Line([T::default(); N]); len.div_ceil(N)], len }
    }
    fn from_slice(v: &[T]) -> Self {
        let mut a = Self::zeros(v.len());
        a.copy_from_slice(v);
        a
    }
}

impl<T, const N: usize> std::ops::Deref for Aligned<T, N> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        // SAFETY: lines are N values of T each, with no padding (checked in
        // `zeros`), and `len ≤ lines × N`.
        unsafe { std::slice::from_raw_parts(self.lines.as_ptr().cast::<T>(), self.len) }
    }
}

impl<T, const N: usize> std::ops::DerefMut for Aligned<T, N> {
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as for `deref`, with the buffer borrowed mutably.
        unsafe { std::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast::<T>(), self.len) }
    }
}

#[derive(Debug, Clone)]
enum Store {
    F32(Aligned<f32, 16>),
    F16(Aligned<f16, 32>),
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

/// The shape of one product for the safe kernels (portable, SIMD128):
/// `rows × cols` packed (padded) weights, `chars` inputs of `cols` values
/// each, outputs `z_stride` apart.
#[derive(Clone, Copy)]
struct Product {
    rows: usize,
    cols: usize,
    chars: usize,
    z_stride: usize,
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
        let data = if half {
            let h: Vec<f16> = packed.iter().map(|&v| f16::from_f32(v)).collect();
            Store::F16(Aligned::from_slice(&h))
        } else {
            Store::F32(Aligned::from_slice(&packed))
        };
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
    /// `chars` inputs, for every padded row (padding rows give zero), with
    /// `kernel`, or the portable loop if this CPU lacks its instructions.
    pub(crate) fn multiply(&self, kernel: Kernel, x: &[f32], chars: usize, z: &mut [f32], z_stride: usize) {
        let (rp, cp) = (self.padded_rows(), self.padded_cols());
        assert!(x.len() >= chars * cp, "input buffer too small");
        assert!(z_stride >= rp && z.len() >= (chars.max(1) - 1) * z_stride + rp, "output buffer too small");
        #[cfg(target_arch = "x86_64")]
        {
            let (w, half) = match &self.data {
                Store::F32(w) => (w.as_ptr().cast::<u8>(), false),
                Store::F16(w) => (w.as_ptr().cast::<u8>(), true),
            };
            let (xp, zp) = (x.as_ptr(), z.as_mut_ptr());
            // One character is bound by memory bandwidth, not arithmetic:
            // it takes the AVX2 kernel, which streams at the floor already.
            let kernel = if kernel == Kernel::Avx512 && chars < 2 { Kernel::Avx2 } else { kernel };
            // SAFETY (both arms): the features were detected and the buffer
            // sizes checked above.
            match kernel {
                Kernel::Avx512 if Kernel::Avx512.is_available() => {
                    // SAFETY: AVX-512F and the AVX2 set were detected (the guard);
                    // buffer sizes were checked at the top of this function.
                    unsafe {
                        if half {
                            x86::avx512::multiply::<true>(w, rp, cp, xp, chars, zp, z_stride)
                        } else {
                            x86::avx512::multiply::<false>(w, rp, cp, xp, chars, zp, z_stride)
                        }
                    }
                    return;
                }
                Kernel::Avx512 | Kernel::Avx2 if Kernel::Avx2.is_available() => {
                    // SAFETY: the AVX2 set was detected (the guard); buffer sizes
                    // were checked at the top of this function.
                    unsafe {
                        if half {
                            x86::multiply::<true>(w, rp, cp, xp, chars, zp, z_stride)
                        } else {
                            x86::multiply::<false>(w, rp, cp, xp, chars, zp, z_stride)
                        }
                    }
                    return;
                }
                _ => {}
            }
        }
        let product = Product { rows: rp, cols: cp, chars, z_stride };
        #[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
        if kernel == Kernel::Simd128 && Kernel::Simd128.is_available() {
            match &self.data {
                Store::F32(w) => simd128::multiply::<f32>(w, x, z, product),
                Store::F16(w) => simd128::multiply::<f16>(w, x, z, product),
            }
            return;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = kernel;
        match &self.data {
            Store::F32(w) => portable::multiply(w, |v| v, x, z, product),
            Store::F16(w) => portable::multiply(w, f16::to_f32, x, z, product),
        }
    }
}

impl PackedMatrix {
    /// One input's products with the rows of panels `panels` only, into `z`
    /// (`(panels.end − panels.start) × PANEL` values: rows
    /// `panels.start · PANEL ..`), for one character's step on several
    /// threads. Each panel is computed as in [`PackedMatrix::multiply`] of
    /// one character, so the band is bit for bit that call's.
    pub(crate) fn multiply_panels(&self, kernel: Kernel, x: &[f32], z: &mut [f32], panels: std::ops::Range<usize>) {
        let (rp, cp) = (self.padded_rows(), self.padded_cols());
        let (p0, p1) = (panels.start, panels.end);
        assert!(p0 <= p1 && p1 * PANEL <= rp, "panels out of range");
        assert!(x.len() >= cp && z.len() >= (p1 - p0) * PANEL, "band buffers too small");
        let band = (p1 - p0) * PANEL;
        #[cfg(target_arch = "x86_64")]
        if kernel != Kernel::Portable && Kernel::Avx2.is_available() {
            // One character always takes the AVX2 kernel (memory-bound).
            // SAFETY: features detected; the band's weights are rows
            // p0·PANEL..p1·PANEL of the packed matrix, sizes checked above.
            unsafe {
                match &self.data {
                    Store::F32(w) => x86::multiply::<false>(
                        w[p0 * PANEL * cp..].as_ptr().cast(),
                        band,
                        cp,
                        x.as_ptr(),
                        1,
                        z.as_mut_ptr(),
                        band,
                    ),
                    Store::F16(w) => x86::multiply::<true>(
                        w[p0 * PANEL * cp..].as_ptr().cast(),
                        band,
                        cp,
                        x.as_ptr(),
                        1,
                        z.as_mut_ptr(),
                        band,
                    ),
                }
            }
            return;
        }
        let _ = kernel;
        let w = p0 * PANEL * cp..p1 * PANEL * cp;
        let product = Product { rows: band, cols: cp, chars: 1, z_stride: band };
        #[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
        if kernel == Kernel::Simd128 && Kernel::Simd128.is_available() {
            match &self.data {
                Store::F32(v) => simd128::multiply::<f32>(&v[w], x, z, product),
                Store::F16(v) => simd128::multiply::<f16>(&v[w], x, z, product),
            }
            return;
        }
        match &self.data {
            Store::F32(v) => portable::multiply(&v[w], |v| v, x, z, product),
            Store::F16(v) => portable::multiply(&v[w], f16::to_f32, x, z, product),
        }
    }
}

/// One character's gated blend of its K expert outputs,
/// `y[r] = Σₖ α[k]·(z[k·n + r] + b[k·n + r])` for `n = y.len()`, then ELU if
/// `activate`. On AVX2 (and AVX-512) the blend takes the same operations in
/// the same order as the portable loop, so it is bit for bit the same; the
/// ELU's `expm1` is a vector polynomial within 2 ulp of libm's, which took
/// about 5 % of a crowd's network time as a scalar call per value.
pub(crate) fn blend(kernel: Kernel, z: &[f32], alpha: &[f32], bias: &[f32], y: &mut [f32], activate: bool) {
    blend_rows(kernel, z, alpha, bias, y.len(), 0, y, activate);
}

/// [`blend`] of rows `r0 .. r0 + y.len()` of `n` only, into `y` (a band of
/// the rows, for one character's step on several threads). Each row is
/// computed as in the whole blend; with `r0` a multiple of 8, so is the
/// split between the vector loop and its scalar tail.
#[allow(clippy::too_many_arguments)]
pub(crate) fn blend_rows(
    kernel: Kernel,
    z: &[f32],
    alpha: &[f32],
    bias: &[f32],
    n: usize,
    r0: usize,
    y: &mut [f32],
    activate: bool,
) {
    assert!(r0 + y.len() <= n, "blend rows out of range");
    assert!(z.len() >= alpha.len() * n && bias.len() >= alpha.len() * n, "blend buffers too small");
    #[cfg(target_arch = "x86_64")]
    if kernel != Kernel::Portable && Kernel::Avx2.is_available() {
        // SAFETY: features detected; sizes checked above.
        unsafe { x86::blend(z, alpha, bias, n, r0, y, activate) };
        return;
    }
    let _ = kernel;
    portable::blend_tail(z, alpha, bias, n, r0, y, 0, activate);
}

/// ELU, `v` for `v > 0`, else `eᵛ − 1`.
#[inline]
pub(crate) fn elu(v: f32) -> f32 {
    if v > 0.0 { v } else { v.exp_m1() }
}

/// The instruction set of the matrix kernels. [`Kernel::detect`] picks the
/// best one this CPU has (capped by `MANN_KERNEL`, [`crate::cpu`]); another
/// can be chosen with [`crate::Mann::set_kernel`] (for comparisons and tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// AVX-512F for batches of characters (also needs AVX2/FMA/F16C: one
    /// character, bound by memory bandwidth rather than arithmetic, runs
    /// the AVX2 kernel).
    Avx512,
    /// AVX2 + FMA + F16C.
    Avx2,
    /// WebAssembly SIMD128 (`wasm32` built with `-C target-feature=+simd128`).
    Simd128,
    /// Plain Rust, any CPU.
    Portable,
}

impl Kernel {
    /// Every kernel, fastest first.
    pub const ALL: [Kernel; 4] = [Kernel::Avx512, Kernel::Avx2, Kernel::Simd128, Kernel::Portable];

    /// The fastest kernel this CPU runs, or the one `MANN_KERNEL` names.
    pub fn detect() -> Self {
        crate::cpu::ceiling()
    }

    /// Whether the kernel may run here: this CPU has its instructions and
    /// `MANN_KERNEL` does not cap the kernels below it. Every call of
    /// vector code checks this first.
    #[inline]
    pub fn is_available(self) -> bool {
        self.is_supported() && crate::cpu::rank(self) <= crate::cpu::rank(crate::cpu::ceiling())
    }

    /// Whether this CPU has the kernel's instructions (whatever `MANN_KERNEL` says).
    pub fn is_supported(self) -> bool {
        crate::cpu::Features::detect().supports(self)
    }

    /// The instructions the kernel uses, for reports.
    pub fn instructions(self) -> &'static str {
        match self {
            Self::Avx512 => "avx512f+avx2+fma+f16c",
            Self::Avx2 => "avx2+fma+f16c",
            Self::Simd128 => "simd128",
            Self::Portable => "portable",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Avx512 => "avx512",
            Self::Avx2 => "avx2",
            Self::Simd128 => "simd128",
            Self::Portable => "portable",
        }
    }
}

impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Kernel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown kernel `{s}` (expected avx512, avx2, simd128 or portable)"))
    }
}

/// Which instructions the kernel in use here uses (for reports).
pub fn simd_kernel_name() -> &'static str {
    Kernel::detect().instructions()
}

/// Sums `v`, reading it once at full speed: the memory-streaming floor that
/// the single-character evaluation is compared with.
pub fn stream_sum(v: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if Kernel::Avx2.is_available() {
        // SAFETY: features detected above.
        return unsafe { x86::stream_sum(v) };
    }
    v.chunks(CHUNK).map(|c| c.iter().sum::<f32>()).sum()
}

/// The fused multiply-add peak of the calling thread on `kernel`'s vector
/// registers, in FLOP/s (two per lane per FMA): the best of 20 short runs
/// of independent FMA chains. `None` for the portable kernel or one this CPU
/// lacks.
pub fn fma_peak_flops(kernel: Kernel) -> Option<f64> {
    #[cfg(target_arch = "x86_64")]
    if kernel != Kernel::Portable && kernel.is_available() {
        let run = || {
            // SAFETY: the kernel's features were detected above.
            unsafe { if kernel == Kernel::Avx512 { x86::avx512::fma_probe(200_000) } else { x86::fma_probe(200_000) } }
        };
        return Some((0..20).map(|_| run()).fold(0.0, f64::max));
    }
    let _ = kernel;
    None
}

mod portable {
    use super::{CHUNK, PANEL, Product, elu};

    /// The blend as plainly written: the reference of the tests.
    #[cfg(test)]
    pub(super) fn blend(z: &[f32], alpha: &[f32], bias: &[f32], y: &mut [f32], activate: bool) {
        let n = y.len();
        y.fill(0.0);
        for (e, &a) in alpha.iter().enumerate() {
            for ((y, &z), &b) in y.iter_mut().zip(&z[e * n..(e + 1) * n]).zip(&bias[e * n..(e + 1) * n]) {
                *y += a * (z + b);
            }
        }
        if activate {
            y.iter_mut().for_each(|v| *v = elu(*v));
        }
    }

    /// The blend of rows `r0 + from .. r0 + y.len()` of `n` into
    /// `y[from..]` (the portable kernel, or a vector kernel's tail): per
    /// row, the same additions in the same order as [`blend`].
    #[allow(clippy::too_many_arguments)]
    pub(super) fn blend_tail(
        z: &[f32],
        alpha: &[f32],
        bias: &[f32],
        n: usize,
        r0: usize,
        y: &mut [f32],
        from: usize,
        activate: bool,
    ) {
        for (i, y) in y.iter_mut().enumerate().skip(from) {
            let r = r0 + i;
            let mut acc = 0.0f32;
            for (e, &a) in alpha.iter().enumerate() {
                acc += a * (z[e * n + r] + bias[e * n + r]);
            }
            *y = if activate { elu(acc) } else { acc };
        }
    }

    pub(super) fn multiply<T: Copy>(w: &[T], widen: impl Fn(T) -> f32, x: &[f32], z: &mut [f32], p: Product) {
        let Product { rows: rp, cols: cp, chars, z_stride } = p;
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

#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
mod simd128;

#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    use super::{CHUNK, PANEL};
    use std::arch::x86_64::*;

    /// See [`super::blend_rows`].
    ///
    /// # Safety
    /// AVX2 and FMA available; `z` and `bias` hold `alpha.len() · n` values,
    /// `r0 + y.len() ≤ n`.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn blend(
        z: &[f32],
        alpha: &[f32],
        bias: &[f32],
        n: usize,
        r0: usize,
        y: &mut [f32],
        activate: bool,
    ) {
        let whole = y.len() / 8 * 8;
        // SAFETY: the caller guarantees AVX2/FMA (this function's contract) and that
        // rows r0..r0 + y.len() of every expert lie in `z` and `bias`; `whole`
        // rows of `y` are written, 8 at a time, within its length.
        unsafe {
            let (zp, bp) = (z.as_ptr().add(r0), bias.as_ptr().add(r0));
            let yp = y.as_mut_ptr();
            for r in (0..whole).step_by(8) {
                let mut acc = _mm256_setzero_ps();
                for (e, &a) in alpha.iter().enumerate() {
                    let zb = _mm256_add_ps(_mm256_loadu_ps(zp.add(e * n + r)), _mm256_loadu_ps(bp.add(e * n + r)));
                    // Multiply, then add: the portable loop's rounding.
                    acc = _mm256_add_ps(acc, _mm256_mul_ps(_mm256_set1_ps(a), zb));
                }
                if activate {
                    acc = elu8(acc);
                }
                _mm256_storeu_ps(yp.add(r), acc);
            }
        }
        super::portable::blend_tail(z, alpha, bias, n, r0, y, whole, activate);
    }

    /// ELU of 8 lanes: `expm1(x) = 2ⁿ·expm1(r) + (2ⁿ − 1)` with
    /// `x = n·ln 2 + r`, |r| ≤ ln 2 / 2, and expm1(r) by its Taylor series to
    /// r⁷ (truncation below 2·10⁻⁸ relative). Written as 2ⁿ·q + (2ⁿ − 1), a
    /// small x (n = 0) keeps its full relative precision, as libm's expm1 does.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn elu8(v: __m256) -> __m256 {
        // Below -87, eˣ − 1 rounds to -1; the clamp also keeps 2ⁿ normal.
        let x = _mm256_max_ps(_mm256_min_ps(v, _mm256_setzero_ps()), _mm256_set1_ps(-87.0));
        let n = _mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(_mm256_mul_ps(
            x,
            _mm256_set1_ps(std::f32::consts::LOG2_E),
        ));
        // Cody–Waite: ln 2 in a short high part (exact n·hi) and the rest.
        let r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693_359_4), x);
        let r = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.121_944_4e-4), r);
        let mut p = _mm256_set1_ps(1.0 / 5040.0);
        for c in [1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5] {
            p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(c));
        }
        let q = _mm256_fmadd_ps(p, _mm256_mul_ps(r, r), r);
        let two_n = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(_mm256_add_epi32(
            _mm256_cvtps_epi32(n),
            _mm256_set1_epi32(127),
        )));
        let e = _mm256_fmadd_ps(two_n, q, _mm256_sub_ps(two_n, _mm256_set1_ps(1.0)));
        _mm256_blendv_ps(e, v, _mm256_cmp_ps::<_CMP_GT_OQ>(v, _mm256_setzero_ps()))
    }

    /// Everything compiled for AVX-512F, called only after
    /// [`Kernel::Avx512`](crate::Kernel::Avx512) is available (the release
    /// binaries' check for stray AVX-512 code allows it only in modules of
    /// this name).
    pub(super) mod avx512 {
        use super::super::{CHUNK, PANEL};
        use std::arch::x86_64::*;

        /// Characters per register block of the AVX-512 kernel: 12 × 2
        /// accumulators + 2 weight registers + 1 input = 27 of the 32 zmm
        /// registers, so each weight load feeds 12 FMAs.
        const MR: usize = 12;
        /// f32 weights of the group of panels that stays in L2 while every block
        /// of characters passes over it (64 KB: 8 panels of 512 columns).
        const GROUP: usize = 8 * PANEL * 512;

        /// A batch with AVX-512F. The panels are taken in groups of about 64 KB
        /// (widened to f32 once per group when stored as f16); blocks of up to
        /// 12 characters pass over a group panel by panel, so a block's inputs
        /// stay in L1 across the group and each weight comes from memory once
        /// per call. In a panel, each 4-row × 8-column chunk (two zmm registers,
        /// two rows each) meets each character's 8 inputs broadcast to both
        /// register halves: two FMAs per character per chunk. The 8 partial
        /// sums of every row are added at the end of the panel, four characters
        /// at a time with shuffles.
        ///
        /// # Safety
        /// AVX-512F and AVX2/FMA/F16C available; buffers as for [`super::multiply`].
        #[target_feature(enable = "avx512f,avx2,fma,f16c")]
        pub(in crate::kernels) unsafe fn multiply<const F16: bool>(
            w: *const u8,
            rp: usize,
            cp: usize,
            x: *const f32,
            chars: usize,
            z: *mut f32,
            z_stride: usize,
        ) {
            let panel = PANEL * cp;
            if F16 && panel > GROUP {
                // Rows longer than the tile: the AVX2 kernel widens as it reads.
                // SAFETY: this function's contract covers the AVX2 kernel's (same
                // buffers, AVX2/F16C implied by AVX-512F being available).
                return unsafe { super::multiply::<true>(w, rp, cp, x, chars, z, z_stride) };
            }
            let per_group = (GROUP / panel).max(1);
            let esize = if F16 { 2 } else { 4 };
            let (panels, chunks, blocks) = (rp / PANEL, cp / CHUNK, chars.div_ceil(MR));
            // Only written (then read) when widening f16 weights.
            let mut tile = std::mem::MaybeUninit::<[f32; GROUP]>::uninit();
            let tp = tile.as_mut_ptr().cast::<f32>();
            // SAFETY: the caller guarantees the buffer sizes (this function's
            // contract); every weight read stays inside the `rp × cp` packed values, the
            // tile is written before it is read, and each character block writes only
            // its own rows of `z`.
            unsafe {
                let mut g0 = 0;
                while g0 < panels {
                    let g1 = (g0 + per_group).min(panels);
                    let wg: *const f32 = if F16 {
                        let src = w.cast::<u16>().add(g0 * panel);
                        // `panel` is a multiple of 32 (4 rows × whole chunks of 8).
                        for i in (0..(g1 - g0) * panel).step_by(16) {
                            _mm512_storeu_ps(tp.add(i), _mm512_cvtph_ps(_mm256_loadu_si256(src.add(i).cast())));
                        }
                        tp
                    } else {
                        w.cast::<f32>().add(g0 * panel)
                    };
                    // The next group streams into L2 while this one computes:
                    // its lines are prefetched a few per panel pass, evenly.
                    let (next, next_end) = (g1 * panel * esize, (g1 + per_group).min(panels) * panel * esize);
                    let per_pass = (next_end - next).div_ceil(64).div_ceil(blocks * (g1 - g0)).max(1);
                    let mut ahead = next;
                    for b in 0..blocks {
                        // Blocks of equal size (±1), each at most MR.
                        let (c0, c1) = (b * chars / blocks, (b + 1) * chars / blocks);
                        let xb = x.add(c0 * cp);
                        for p in g0..g1 {
                            for _ in 0..per_pass {
                                if ahead < next_end {
                                    _mm_prefetch::<_MM_HINT_T1>(w.add(ahead).cast());
                                    ahead += 64;
                                }
                            }
                            let (wp, zp) = (wg.add((p - g0) * panel), z.add(c0 * z_stride + p * PANEL));
                            match c1 - c0 {
                                12 => panel512::<12>(wp, chunks, xb, cp, zp, z_stride),
                                11 => panel512::<11>(wp, chunks, xb, cp, zp, z_stride),
                                10 => panel512::<10>(wp, chunks, xb, cp, zp, z_stride),
                                9 => panel512::<9>(wp, chunks, xb, cp, zp, z_stride),
                                8 => panel512::<8>(wp, chunks, xb, cp, zp, z_stride),
                                7 => panel512::<7>(wp, chunks, xb, cp, zp, z_stride),
                                6 => panel512::<6>(wp, chunks, xb, cp, zp, z_stride),
                                5 => panel512::<5>(wp, chunks, xb, cp, zp, z_stride),
                                4 => panel512::<4>(wp, chunks, xb, cp, zp, z_stride),
                                3 => panel512::<3>(wp, chunks, xb, cp, zp, z_stride),
                                2 => panel512::<2>(wp, chunks, xb, cp, zp, z_stride),
                                1 => panel512::<1>(wp, chunks, xb, cp, zp, z_stride),
                                _ => {}
                            }
                        }
                    }
                    g0 = g1;
                }
            }
        }

        /// C characters × one f32 panel of 4 rows over all column chunks.
        // The accumulators are indexed [character][half] from two loops; iterators would hide that layout.
        #[allow(clippy::needless_range_loop)]
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn panel512<const C: usize>(
            w: *const f32,
            chunks: usize,
            x: *const f32,
            cp: usize,
            z: *mut f32,
            z_stride: usize,
        ) {
            // SAFETY: the caller passes a panel of `chunks` chunks at `w` and C
            // characters of `cp` inputs at `x`, and `z` with room for C rows of stride
            // `z_stride` (see `multiply`).
            unsafe {
                // acc[c][h]: rows 2h and 2h + 1 of character c, 8 lanes each.
                let mut acc = [[_mm512_setzero_ps(); 2]; C];
                for j in 0..chunks {
                    let w0 = _mm512_loadu_ps(w.add(j * PANEL * CHUNK));
                    let w1 = _mm512_loadu_ps(w.add(j * PANEL * CHUNK + 16));
                    for c in 0..C {
                        // The character's 8 inputs in both 256-bit halves (the
                        // f64x4 broadcast is AVX-512F; the f32x8 one needs DQ).
                        let xv =
                            _mm512_castpd_ps(_mm512_broadcast_f64x4(_mm256_loadu_pd(x.add(c * cp + j * CHUNK).cast())));
                        acc[c][0] = _mm512_fmadd_ps(xv, w0, acc[c][0]);
                        acc[c][1] = _mm512_fmadd_ps(xv, w1, acc[c][1]);
                    }
                }
                let mut c = 0;
                while c < C {
                    let mut a = [_mm512_setzero_ps(); 4];
                    let mut b = [_mm512_setzero_ps(); 4];
                    let n = (C - c).min(4);
                    for i in 0..n {
                        a[i] = acc[c + i][0];
                        b[i] = acc[c + i][1];
                    }
                    let sums = reduce4(a, b);
                    let zc = z.add(c * z_stride);
                    _mm_storeu_ps(zc, _mm512_castps512_ps128(sums));
                    if n > 1 {
                        _mm_storeu_ps(zc.add(z_stride), _mm512_extractf32x4_ps::<1>(sums));
                    }
                    if n > 2 {
                        _mm_storeu_ps(zc.add(2 * z_stride), _mm512_extractf32x4_ps::<2>(sums));
                    }
                    if n > 3 {
                        _mm_storeu_ps(zc.add(3 * z_stride), _mm512_extractf32x4_ps::<3>(sums));
                    }
                    c += 4;
                }
            }
        }

        /// The 16 row sums of 4 characters × 4 rows, character-major: `a[c]`
        /// holds rows 0 and 1 of character c (8 partial sums each, one per
        /// 256-bit half), `b[c]` rows 2 and 3.
        #[inline]
        #[target_feature(enable = "avx512f")]
        fn reduce4(a: [__m512; 4], b: [__m512; 4]) -> __m512 {
            // Each step halves the partial sums per (character, row) and doubles
            // the (character, row) pairs per register. s[c]: 128-bit lane r =
            // row r of character c, 4 partials.
            let mut s = [_mm512_setzero_ps(); 4];
            for (s, (&a, &b)) in s.iter_mut().zip(a.iter().zip(&b)) {
                *s = _mm512_add_ps(_mm512_shuffle_f32x4::<0x88>(a, b), _mm512_shuffle_f32x4::<0xDD>(a, b));
            }
            // u: lane r = [c, c, c + 1, c + 1] partial pairs of row r.
            let u01 = _mm512_add_ps(_mm512_shuffle_ps::<0x44>(s[0], s[1]), _mm512_shuffle_ps::<0xEE>(s[0], s[1]));
            let u23 = _mm512_add_ps(_mm512_shuffle_ps::<0x44>(s[2], s[3]), _mm512_shuffle_ps::<0xEE>(s[2], s[3]));
            // f: lane r = row r of characters 0..4; transpose to character-major.
            let f = _mm512_add_ps(_mm512_shuffle_ps::<0x88>(u01, u23), _mm512_shuffle_ps::<0xDD>(u01, u23));
            _mm512_permutexvar_ps(_mm512_setr_epi32(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15), f)
        }

        /// Floating-point operations per second of fused multiply-adds on
        /// 512-bit registers on the calling thread (see [`super::fma_probe`]).
        ///
        /// # Safety
        /// AVX-512F available.
        #[target_feature(enable = "avx512f")]
        pub(in crate::kernels) unsafe fn fma_probe(iterations: usize) -> f64 {
            // Opaque operands: constant ones let the compiler fold the loop.
            let (a, b, one) = std::hint::black_box((0.999_9f32, 1e-4f32, 1.0f32));
            let t = std::time::Instant::now();
            let (a, b) = (_mm512_set1_ps(a), _mm512_set1_ps(b));
            let mut acc = [_mm512_set1_ps(one); 12];
            for _ in 0..iterations {
                for v in acc.iter_mut() {
                    *v = _mm512_fmadd_ps(*v, a, b);
                }
            }
            let mut s = _mm512_setzero_ps();
            for v in acc {
                s = _mm512_add_ps(s, v);
            }
            std::hint::black_box(s);
            (iterations * 12 * 16 * 2) as f64 / t.elapsed().as_secs_f64()
        }
    }

    /// Floating-point operations per second of fused multiply-adds on 256-bit
    /// registers on the calling thread: 12 independent chains, more than FMA
    /// latency × units needs, so throughput is the limit. (The 512-bit probe
    /// is [`avx512::fma_probe`]: one generic function for both compiled the
    /// 256-bit one for AVX-512 too, and its loop count conversion used an
    /// AVX-512 instruction.)
    ///
    /// # Safety
    /// AVX2/FMA available.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn fma_probe(iterations: usize) -> f64 {
        // Opaque operands: constant ones let the compiler fold the loop.
        let (a, b, one) = std::hint::black_box((0.999_9f32, 1e-4f32, 1.0f32));
        let t = std::time::Instant::now();
        let (a, b) = (_mm256_set1_ps(a), _mm256_set1_ps(b));
        let mut acc = [_mm256_set1_ps(one); 12];
        for _ in 0..iterations {
            for v in acc.iter_mut() {
                *v = _mm256_fmadd_ps(*v, a, b);
            }
        }
        let mut s = _mm256_setzero_ps();
        for v in acc {
            s = _mm256_add_ps(s, v);
        }
        std::hint::black_box(s);
        (iterations * 12 * 8 * 2) as f64 / t.elapsed().as_secs_f64()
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
        // SAFETY: the caller guarantees AVX2/FMA/F16C and the buffer sizes
        // (this function's contract): panels are read within `rp × cp` values,
        // inputs within `chars × cp`, outputs within the documented `z` extent.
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
        // SAFETY: the caller guarantees F16C/AVX2 and that 8 values from
        // `index` lie in the weights.
        unsafe {
            if F16 {
                _mm256_cvtph_ps(_mm_loadu_si128(w.cast::<u16>().add(index).cast()))
            } else {
                _mm256_loadu_ps(w.cast::<f32>().add(index))
            }
        }
    }

    /// The sum of a vector's 8 lanes, ((0+4) + (2+6)) + ((1+5) + (3+7)), for
    /// this crate's and `mann-train`'s AVX2 kernels (one home: both sum
    /// their dot products in this order).
    ///
    /// Enabled for AVX2 and FMA, the features both crates' AVX2 kernels
    /// share, so that it inlines into either. A safe function: code compiled
    /// with those features calls it as it is; other code must first know
    /// the CPU has them (`Kernel::Avx2.is_available()`) and call it in an
    /// `unsafe` block that says so.
    #[doc(hidden)]
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub fn hsum(v: __m256) -> f32 {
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
        // SAFETY: the caller passes C characters of `cp` inputs at `x`, one
        // panel of `cp / CHUNK` chunks at `w` and room for C rows at `z`.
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

    /// Exact (f64) products and the sum of the products' magnitudes, which
    /// bounds the rounding error of any f32 summation order.
    fn reference(w: &[f32], rows: usize, cols: usize, x: &[f32], chars: usize) -> (Vec<f64>, Vec<f64>) {
        let (mut z, mut mag) = (vec![0.0; rows * chars], vec![0.0; rows * chars]);
        for c in 0..chars {
            for r in 0..rows {
                let terms = (0..cols).map(|k| x[c * cols + k] as f64 * w[r * cols + k] as f64);
                z[c * rows + r] = terms.clone().sum();
                mag[c * rows + r] = terms.map(f64::abs).sum();
            }
        }
        (z, mag)
    }

    /// Uniform values in [-1, 1) from a fixed-seed xorshift.
    fn random(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 40) as f32 / (1u64 << 23) as f32 - 1.0
            })
            .collect()
    }

    fn check(half: bool, kernel: Kernel) {
        assert!(kernel.is_available(), "{kernel} is not available here");
        // Padding of rows, columns and character blocks; the crowd sizes
        // 1, 3, 17, 128 on a matrix of the network's width; and rows too long
        // for the AVX-512 kernel's f16 tile (its AVX2 fallback).
        let cases: &[(usize, usize, usize)] = &[
            (1, 1, 1),
            (7, 13, 1),
            (9, 19, 5),
            (5, 32, 7),
            (16, 480, 4),
            (3, 9, 2),
            (40, 480, 1),
            (40, 480, 3),
            (40, 480, 17),
            (37, 480, 128),
            (5, 4100, 3),
        ];
        for (case, &(rows, cols, chars)) in cases.iter().enumerate() {
            let w = random(rows * cols, 2 * case as u64 + 1);
            let x = random(chars * cols, 2 * case as u64 + 2);
            let m = PackedMatrix::pack(&w, rows, cols, half);
            let wr: Vec<f32> = w.iter().map(|&v| if half { f16::from_f32(v).to_f32() } else { v }).collect();
            let (expected, magnitude) = reference(&wr, rows, cols, &x, chars);
            let cp = m.padded_cols();
            let mut xp = vec![0.0; chars * cp];
            for c in 0..chars {
                xp[c * cp..c * cp + cols].copy_from_slice(&x[c * cols..(c + 1) * cols]);
            }
            let stride = m.padded_rows() + 3;
            let mut z = vec![f32::NAN; chars * stride];
            m.multiply(kernel, &xp, chars, &mut z, stride);
            // Any order of summing n f32 products (FMA or not) is within
            // γₙ·Σ|wₖxₖ| of the exact sum, γₙ = nu/(1 − nu), u = 2⁻²⁴
            // (Higham, Accuracy and Stability of Numerical Algorithms, §3.1).
            let u = 2f64.powi(-24);
            let gamma = cp as f64 * u / (1.0 - cp as f64 * u);
            for c in 0..chars {
                for r in 0..rows {
                    let (a, b, bound) =
                        (z[c * stride + r] as f64, expected[c * rows + r], gamma * magnitude[c * rows + r]);
                    assert!(
                        (a - b).abs() <= bound,
                        "{kernel} {rows}x{cols}x{chars} half={half} z[{c}][{r}]: {a} vs {b} (bound {bound:.2e})"
                    );
                }
                for r in rows..m.padded_rows() {
                    assert_eq!(z[c * stride + r], 0.0, "{kernel}: padding row {r} must be zero");
                }
                for r in m.padded_rows()..stride {
                    assert!(z[c * stride + r].is_nan(), "{kernel}: wrote past the padded rows");
                }
            }
        }
    }

    #[test]
    fn every_kernel_here_matches_the_exact_products() {
        let here: Vec<Kernel> = Kernel::ALL.into_iter().filter(|k| k.is_available()).collect();
        assert!(here.contains(&Kernel::Portable) && here[0] == Kernel::detect());
        for kernel in here {
            check(false, kernel);
            check(true, kernel);
        }
    }

    /// On the project's machine (AVX-512) every path must really be tested;
    /// elsewhere, the ones that exist.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx512_kernel_implies_the_avx2_one() {
        if Kernel::Avx512.is_available() {
            assert!(Kernel::Avx2.is_available());
            assert_eq!(Kernel::detect(), Kernel::Avx512);
        }
    }

    #[test]
    fn every_kernel_blends_like_the_portable_loop_and_elu_is_within_2_ulp() {
        // ELU alone (one expert of weight 1): values over the whole range,
        // tiny ones (where eˣ − 1 would cancel), and odd lengths for tails.
        let mut x: Vec<f32> = (0..20_001).map(|i| -100.0 + i as f32 * 0.0053).collect();
        x.extend((0..200).map(|i| -(2f32.powi(-(i % 60)) * (1.0 + i as f32 * 1e-3))));
        x.extend([0.0, -0.0, f32::MIN_POSITIVE, -f32::MIN_POSITIVE, -87.5, -1e30, 3.0]);
        let zero = vec![0.0; x.len()];
        for kernel in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
            let mut y = vec![f32::NAN; x.len()];
            blend(kernel, &x, &[1.0], &zero, &mut y, true);
            for (&v, &e) in x.iter().zip(&y) {
                let want = if v > 0.0 { v as f64 } else { (v as f64).exp_m1() };
                let ulp = (want.abs() as f32).max(f32::MIN_POSITIVE) * f32::EPSILON;
                assert!((e as f64 - want).abs() <= 2.0 * ulp as f64, "{kernel}: elu({v:e}) = {e:e}, want {want:e}");
            }
            // The blend of 8 experts over 363 rows (the output layer: a tail
            // of 3) is the portable loop's, bit for bit.
            let (k, n) = (8, 363);
            let (z, b, a) = (random(k * n, 11), random(k * n, 12), random(k, 13));
            for activate in [false, true] {
                let (mut got, mut want) = (vec![0.0; n], vec![0.0; n]);
                blend(kernel, &z, &a, &b, &mut got, activate);
                portable::blend(&z, &a, &b, &mut want, false);
                if activate {
                    want.iter_mut().for_each(|v| *v = elu(*v));
                }
                for (r, (g, w)) in got.iter().zip(&want).enumerate() {
                    if activate {
                        assert!(
                            (g - w).abs() <= 2.0 * w.abs().max(f32::MIN_POSITIVE) * f32::EPSILON,
                            "{kernel} row {r}: {g} vs {w}"
                        );
                    } else {
                        assert_eq!(g.to_bits(), w.to_bits(), "{kernel} row {r}: {g} vs {w}");
                    }
                }
            }
        }
    }

    #[test]
    fn kernel_names_parse_back() {
        for k in Kernel::ALL {
            assert_eq!(k.name().parse::<Kernel>(), Ok(k));
        }
        assert!("sse".parse::<Kernel>().is_err());
    }

    #[test]
    fn fma_peak_is_measured_for_vector_kernels_only() {
        assert_eq!(fma_peak_flops(Kernel::Portable), None);
        for k in [Kernel::Avx512, Kernel::Avx2] {
            assert_eq!(fma_peak_flops(k).is_some(), k.is_available());
        }
    }

    #[test]
    fn stream_sum_adds_everything() {
        let v: Vec<f32> = (0..1003).map(|i| i as f32).collect();
        assert_eq!(stream_sum(&v), (0..1003).sum::<i32>() as f32);
    }
}
