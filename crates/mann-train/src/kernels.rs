//! The products of a training step that touch the big expert weight
//! matrices `W` (R × C, row-major) themselves:
//!
//! * forward, `Z = X·Wᵀ` (N × R): dot products of input rows with weight rows;
//! * backward into the layer input, `dX = dZ·W` (N × C): sums of weight rows;
//! * the weight gradient `dW = dZᵀ·X` (R × C), alone ([`weight_grad`]) or
//!   fused with the AdamW step ([`weight_grad_adam`]).
//!
//! A general GEMM (`matrixmultiply`) first copies `W` into its own panel
//! layout on every call — 22 MB read and written per product, which profiled
//! as a third of a paper-sized training step — and allocates its packing
//! buffers each time (large enough to be mapped and unmapped, which showed
//! as TLB shootdowns). These kernels read `W` in place, one block of rows at
//! a time, and run every sample of the thread's share over that block while
//! it is in L1, so `W` streams from memory once per product. The weight
//! gradient, whose inner dimension is only the batch, is written straight
//! from the operands, or not written at all by the fused update.
//!
//! Each product has an AVX-512 version (32 registers, 16 lanes, masked
//! tails); forward and backward also have an AVX2/FMA version. Otherwise
//! they fall back to the general GEMM, and the trainer to the unfused update.
//! Which of them may run is `mann_core::cpu`'s rule (CPU features detected
//! once, capped by `MANN_KERNEL`).

use crate::gemm::{M, gemm};
use crate::optim::AdamStep;

/// `z[n·R + r] = dot(x[n], w[r])`.
pub(crate) fn forward(w: &[f32], rows: usize, cols: usize, x: &[f32], n: usize, z: &mut [f32]) {
    assert!(w.len() >= rows * cols && x.len() >= n * cols && z.len() >= n * rows);
    #[cfg(target_arch = "x86_64")]
    {
        if avx512::available() {
            // SAFETY: features detected, sizes asserted above.
            unsafe { avx512::forward(w.as_ptr(), rows, cols, x.as_ptr(), n, z.as_mut_ptr()) };
            return;
        }
        if x86::available() {
            // SAFETY: features detected, sizes asserted above.
            unsafe { x86::forward(w.as_ptr(), rows, cols, x.as_ptr(), n, z.as_mut_ptr()) };
            return;
        }
    }
    gemm(M::new(x, n, cols), M::new(w, rows, cols).t(), 0.0, z);
}

/// `dx[n·C + c] = Σ_r dz[n·R + r]·w[r·C + c]`.
pub(crate) fn backward_input(w: &[f32], rows: usize, cols: usize, dz: &[f32], n: usize, dx: &mut [f32]) {
    assert!(w.len() >= rows * cols && dz.len() >= n * rows && dx.len() >= n * cols);
    #[cfg(target_arch = "x86_64")]
    {
        if avx512::available() {
            // dx (n × cols) = dz (n × rows) · w (rows × cols); w streamed in
            // blocks of rows that stay in L1 while every sample passes.
            // SAFETY: features detected, sizes asserted above.
            unsafe { avx512::a_times_b(n, rows, cols, dz.as_ptr(), rows, 1, w.as_ptr(), cols, dx.as_mut_ptr(), cols) };
            return;
        }
        if x86::available() {
            // SAFETY: features detected, sizes asserted above.
            unsafe { x86::backward_input(w.as_ptr(), rows, cols, dz.as_ptr(), n, dx.as_mut_ptr()) };
            return;
        }
    }
    gemm(M::new(dz, n, rows), M::new(w, rows, cols), 0.0, dx);
}

/// The weight gradient `dw[r·C + c] = Σ_n dz[n·R + r]·x[n·C + c]`
/// (overwriting `dw`, R × C).
pub(crate) fn weight_grad(dz: &[f32], rows: usize, x: &[f32], cols: usize, n: usize, dw: &mut [f32]) {
    assert!(dz.len() >= n * rows && x.len() >= n * cols && dw.len() >= rows * cols);
    #[cfg(target_arch = "x86_64")]
    if avx512::available() {
        // dw (rows × cols) = dzᵀ (rows × n) · x (n × cols).
        // SAFETY: features detected, sizes asserted above.
        unsafe { avx512::a_times_b(rows, n, cols, dz.as_ptr(), 1, rows, x.as_ptr(), cols, dw.as_mut_ptr(), cols) };
        return;
    }
    gemm(M::new(dz, n, rows).t(), M::new(x, n, cols), 0.0, dw);
}

/// One worker's share of a batch, for the weight gradient of an expert
/// layer: `dz` (n × R) and the layer's input `x` (n × C).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Share<'a> {
    pub dz: &'a [f32],
    pub x: &'a [f32],
    pub n: usize,
}

/// Whether [`weight_grad_adam`] runs on this CPU.
pub(crate) fn fused_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    return avx512::available();
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Rows `r0 .. r0 + w.len() / cols` of an expert layer's weights (R × C):
/// their gradient summed over the shares, and the AdamW step applied to them
/// and their moments `m`, `v` in place. A 4 × 64 tile of the gradient lives
/// only in registers, so the 22 MB gradient of a paper-sized model is never
/// written, summed across threads or read back.
#[allow(clippy::too_many_arguments)]
pub(crate) fn weight_grad_adam(
    shares: &[Share<'_>],
    rows: usize,
    cols: usize,
    r0: usize,
    w: &mut [f32],
    m: &mut [f32],
    v: &mut [f32],
    step: &AdamStep,
) {
    assert!(fused_available(), "the fused update needs AVX-512");
    let nr = w.len() / cols;
    assert!(w.len() == nr * cols && m.len() == w.len() && v.len() == w.len() && r0 + nr <= rows);
    for s in shares {
        assert!(s.dz.len() >= s.n * rows && s.x.len() >= s.n * cols);
    }
    #[cfg(target_arch = "x86_64")]
    // SAFETY: features and sizes checked above; w, m, v are distinct borrows.
    unsafe {
        avx512::weight_grad_adam(shares, rows, cols, r0, nr, w.as_mut_ptr(), m.as_mut_ptr(), v.as_mut_ptr(), step)
    };
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

    use crate::optim::AdamStep;

    /// The one rule of `mann_core::cpu`, `MANN_KERNEL` included.
    pub(super) fn available() -> bool {
        mann_core::Kernel::Avx512.is_available()
    }

    /// Lanes `0..n` of a 16-lane vector (all of them for `n ≥ 16`).
    #[inline]
    fn lanes(n: usize) -> __mmask16 {
        if n >= 16 { 0xffff } else { ((1u32 << n) - 1) as __mmask16 }
    }

    /// # Safety
    /// AVX-512F available; `w` R×C, `x` N×C, `z` N×R valid.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn forward(w: *const f32, rows: usize, cols: usize, x: *const f32, n: usize, z: *mut f32) {
        macro_rules! tile {
            ($c:literal, $r:literal, $wr:expr, $xc:expr, $zc:expr) => {
                dots::<$c, $r>($wr, cols, $xc, $zc, rows)
            };
        }
        // SAFETY: the caller guarantees the features and buffer sizes of this
        // function's `# Safety` contract; every access below stays within them.
        unsafe {
            let mut r = 0;
            while r < rows {
                let rr = (rows - r).min(4);
                let mut c = 0;
                while c < n {
                    let cc = (n - c).min(4);
                    let (wr, xc, zc) = (w.add(r * cols), x.add(c * cols), z.add(c * rows + r));
                    match (cc, rr) {
                        (4, 4) => tile!(4, 4, wr, xc, zc),
                        (3, 4) => tile!(3, 4, wr, xc, zc),
                        (2, 4) => tile!(2, 4, wr, xc, zc),
                        (1, 4) => tile!(1, 4, wr, xc, zc),
                        (4, 3) => tile!(4, 3, wr, xc, zc),
                        (3, 3) => tile!(3, 3, wr, xc, zc),
                        (2, 3) => tile!(2, 3, wr, xc, zc),
                        (1, 3) => tile!(1, 3, wr, xc, zc),
                        (4, 2) => tile!(4, 2, wr, xc, zc),
                        (3, 2) => tile!(3, 2, wr, xc, zc),
                        (2, 2) => tile!(2, 2, wr, xc, zc),
                        (1, 2) => tile!(1, 2, wr, xc, zc),
                        (4, _) => tile!(4, 1, wr, xc, zc),
                        (3, _) => tile!(3, 1, wr, xc, zc),
                        (2, _) => tile!(2, 1, wr, xc, zc),
                        _ => tile!(1, 1, wr, xc, zc),
                    }
                    c += cc;
                }
                r += rr;
            }
        }
    }

    /// C inputs × R weight rows of dot products, 16 lanes at a time; the
    /// last partial vector is a masked load (masked lanes read as zero).
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn dots<const C: usize, const R: usize>(
        w: *const f32,
        cols: usize,
        x: *const f32,
        z: *mut f32,
        z_stride: usize,
    ) {
        // SAFETY: the caller guarantees the features and buffer sizes of this
        // function's `# Safety` contract; every access below stays within them.
        unsafe {
            let mut acc = [[_mm512_setzero_ps(); R]; C];
            let mut k = 0;
            while k < cols {
                let m = lanes(cols - k);
                let mut wv = [_mm512_setzero_ps(); R];
                for (r, v) in wv.iter_mut().enumerate() {
                    *v = _mm512_maskz_loadu_ps(m, w.add(r * cols + k));
                }
                for (c, acc_c) in acc.iter_mut().enumerate() {
                    let xv = _mm512_maskz_loadu_ps(m, x.add(c * cols + k));
                    for (a, &wr) in acc_c.iter_mut().zip(&wv) {
                        *a = _mm512_fmadd_ps(xv, wr, *a);
                    }
                }
                k += 16;
            }
            for (c, acc_c) in acc.iter().enumerate() {
                for (r, &a) in acc_c.iter().enumerate() {
                    *z.add(c * z_stride + r) = _mm512_reduce_add_ps(a);
                }
            }
        }
    }

    /// `c[i·ldc + j] = Σ_k a[i·sa_i + k·sa_k]·b[k·ldb + j]` for `i < m`,
    /// `k < kk`, `j < ncols`, overwriting `c`. Entries of `a` are broadcast,
    /// rows of `b` and `c` are vectors, so either operand order of a product
    /// with a row-major right factor fits (`a` may be read transposed).
    ///
    /// # Safety
    /// AVX-512F available; the strided extents of `a`, `b` and `c` valid, `c`
    /// not aliasing `a` or `b`.
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn a_times_b(
        m: usize,
        kk: usize,
        ncols: usize,
        a: *const f32,
        sa_i: usize,
        sa_k: usize,
        b: *const f32,
        ldb: usize,
        c: *mut f32,
        ldc: usize,
    ) {
        // 128 rows of a 64-column panel of `b` (32 KB) stay in L1 while
        // every row of `c` passes over them.
        const KC: usize = 128;
        const W: usize = 64;
        // SAFETY: the caller guarantees the features and buffer sizes of this
        // function's `# Safety` contract; every access below stays within them.
        unsafe {
            if kk == 0 {
                for i in 0..m {
                    std::ptr::write_bytes(c.add(i * ldc), 0, ncols);
                }
                return;
            }
            let mut k0 = 0;
            while k0 < kk {
                let kc = (kk - k0).min(KC);
                let mut j0 = 0;
                while j0 < ncols {
                    let masks = [0, 16, 32, 48].map(|o| lanes(ncols.saturating_sub(j0 + o)));
                    let mut i0 = 0;
                    while i0 < m {
                        let ii = (m - i0).min(4);
                        let t = Tile { a: a.add(i0 * sa_i + k0 * sa_k), sa_i, sa_k, b: b.add(k0 * ldb + j0), ldb };
                        let cp = c.add(i0 * ldc + j0);
                        let acc = k0 > 0;
                        match ii {
                            4 => t.run::<4>(kc, &masks, cp, ldc, acc),
                            3 => t.run::<3>(kc, &masks, cp, ldc, acc),
                            2 => t.run::<2>(kc, &masks, cp, ldc, acc),
                            _ => t.run::<1>(kc, &masks, cp, ldc, acc),
                        }
                        i0 += ii;
                    }
                    j0 += W;
                }
                k0 += kc;
            }
        }
    }

    struct Tile {
        a: *const f32,
        sa_i: usize,
        sa_k: usize,
        b: *const f32,
        ldb: usize,
    }

    impl Tile {
        /// Adds `kc` steps of `k` into I rows × 4 vectors of accumulators.
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn accumulate<const I: usize>(&self, kc: usize, masks: &[__mmask16; 4], acc: &mut [[__m512; 4]; I]) {
            // SAFETY: the caller guarantees the features and buffer sizes of this
            // function's `# Safety` contract; every access below stays within them.
            unsafe {
                for k in 0..kc {
                    let bp = self.b.add(k * self.ldb);
                    // Past the last column the address is never dereferenced (mask 0).
                    let bv = [0, 1, 2, 3].map(|v| _mm512_maskz_loadu_ps(masks[v], bp.wrapping_add(16 * v)));
                    for (i, row) in acc.iter_mut().enumerate() {
                        let av = _mm512_set1_ps(*self.a.add(i * self.sa_i + k * self.sa_k));
                        for (x, &bv) in row.iter_mut().zip(&bv) {
                            *x = _mm512_fmadd_ps(av, bv, *x);
                        }
                    }
                }
            }
        }

        /// I rows × 4 vectors of `c`, over `kc` steps of `k`; adds to the
        /// stored values when `accumulate`.
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn run<const I: usize>(
            &self,
            kc: usize,
            masks: &[__mmask16; 4],
            c: *mut f32,
            ldc: usize,
            accumulate: bool,
        ) {
            // SAFETY: the caller guarantees the features and buffer sizes of this
            // function's `# Safety` contract; every access below stays within them.
            unsafe {
                let mut acc = [[_mm512_setzero_ps(); 4]; I];
                if accumulate {
                    for (i, row) in acc.iter_mut().enumerate() {
                        for (v, x) in row.iter_mut().enumerate() {
                            *x = _mm512_maskz_loadu_ps(masks[v], c.wrapping_add(i * ldc + 16 * v));
                        }
                    }
                }
                self.accumulate::<I>(kc, masks, &mut acc);
                for (i, row) in acc.iter().enumerate() {
                    for (v, &x) in row.iter().enumerate() {
                        _mm512_mask_storeu_ps(c.wrapping_add(i * ldc + 16 * v), masks[v], x);
                    }
                }
            }
        }
    }

    /// See [`super::weight_grad_adam`]; `w`, `m`, `v` point at row `r0`.
    ///
    /// # Safety
    /// AVX-512F available; `nr` rows of `cols` valid at `w`, `m`, `v`; each
    /// share's `dz` (n × rows) and `x` (n × cols) valid.
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn weight_grad_adam(
        shares: &[super::Share<'_>],
        rows: usize,
        cols: usize,
        r0: usize,
        nr: usize,
        w: *mut f32,
        m: *mut f32,
        v: *mut f32,
        step: &AdamStep,
    ) {
        // SAFETY: the caller guarantees the features and buffer sizes of this
        // function's `# Safety` contract; every access below stays within them.
        unsafe {
            let mut i0 = 0;
            while i0 < nr {
                let ii = (nr - i0).min(4);
                let mut j0 = 0;
                while j0 < cols {
                    let masks = [0, 16, 32, 48].map(|o| lanes(cols.saturating_sub(j0 + o)));
                    let at = i0 * cols + j0;
                    let (w, m, v) = (w.add(at), m.add(at), v.add(at));
                    let r = r0 + i0;
                    match ii {
                        4 => grad_adam_tile::<4>(shares, rows, cols, r, j0, &masks, [w, m, v], step),
                        3 => grad_adam_tile::<3>(shares, rows, cols, r, j0, &masks, [w, m, v], step),
                        2 => grad_adam_tile::<2>(shares, rows, cols, r, j0, &masks, [w, m, v], step),
                        _ => grad_adam_tile::<1>(shares, rows, cols, r, j0, &masks, [w, m, v], step),
                    }
                    j0 += 64;
                }
                i0 += ii;
            }
        }
    }

    /// Rows `r .. r + I`, columns `j0 .. j0 + 64` (masked): gradient over all
    /// shares, then [`AdamStep::element`] in the same operation order.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn grad_adam_tile<const I: usize>(
        shares: &[super::Share<'_>],
        rows: usize,
        cols: usize,
        r: usize,
        j0: usize,
        masks: &[__mmask16; 4],
        [w, m, v]: [*mut f32; 3],
        s: &AdamStep,
    ) {
        // SAFETY: the caller guarantees the features and buffer sizes of this
        // function's `# Safety` contract; every access below stays within them.
        unsafe {
            let mut acc = [[_mm512_setzero_ps(); 4]; I];
            for sh in shares {
                let t = Tile { a: sh.dz.as_ptr().add(r), sa_i: 1, sa_k: rows, b: sh.x.as_ptr().add(j0), ldb: cols };
                t.accumulate::<I>(sh.n, masks, &mut acc);
            }
            let k = _mm512_set1_ps;
            let (b1, nb1, b2, nb2) = (k(s.beta1), k(1.0 - s.beta1), k(s.beta2), k(1.0 - s.beta2));
            let (c1, c2, eps, lr, eta, decay) = (k(s.c1), k(s.c2), k(s.epsilon), k(s.lr), k(s.eta), k(s.decay));
            for (i, row) in acc.iter().enumerate() {
                for (j, &g) in row.iter().enumerate() {
                    let (mask, off) = (masks[j], i * cols + 16 * j);
                    let (wp, mp, vp) = (w.wrapping_add(off), m.wrapping_add(off), v.wrapping_add(off));
                    let p = _mm512_maskz_loadu_ps(mask, wp);
                    let mo = _mm512_add_ps(_mm512_mul_ps(b1, _mm512_maskz_loadu_ps(mask, mp)), _mm512_mul_ps(nb1, g));
                    let vo = _mm512_add_ps(
                        _mm512_mul_ps(b2, _mm512_maskz_loadu_ps(mask, vp)),
                        _mm512_mul_ps(_mm512_mul_ps(nb2, g), g),
                    );
                    let adam = _mm512_div_ps(
                        _mm512_mul_ps(lr, _mm512_mul_ps(mo, c1)),
                        _mm512_add_ps(_mm512_sqrt_ps(_mm512_mul_ps(vo, c2)), eps),
                    );
                    let step = _mm512_add_ps(adam, _mm512_mul_ps(decay, p));
                    _mm512_mask_storeu_ps(wp, mask, _mm512_sub_ps(p, _mm512_mul_ps(eta, step)));
                    _mm512_mask_storeu_ps(mp, mask, mo);
                    _mm512_mask_storeu_ps(vp, mask, vo);
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    // The horizontal sum is mann-core's, so both crates sum lanes in one order.
    use mann_core::hsum;
    use std::arch::x86_64::*;

    /// The one rule of `mann_core::cpu`, `MANN_KERNEL` included (the AVX2
    /// set has F16C too, which these kernels do not use).
    pub(super) fn available() -> bool {
        mann_core::Kernel::Avx2.is_available()
    }

    /// # Safety
    /// AVX2/FMA available; `w` R×C, `x` N×C, `z` N×R valid.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn forward(w: *const f32, rows: usize, cols: usize, x: *const f32, n: usize, z: *mut f32) {
        // SAFETY: the caller guarantees the features and buffer sizes of this
        // function's `# Safety` contract; every access below stays within them.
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
        // SAFETY: the caller guarantees the features and buffer sizes of this
        // function's `# Safety` contract; every access below stays within them.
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
        // SAFETY: the caller guarantees the features and buffer sizes of this
        // function's `# Safety` contract; every access below stays within them.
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

    fn operands(rows: usize, cols: usize, n: usize) -> [Vec<f32>; 3] {
        let w: Vec<f32> = (0..rows * cols).map(|i| ((i * 31 % 97) as f32 - 48.0) / 48.0).collect();
        let x: Vec<f32> = (0..n * cols).map(|i| ((i * 17 % 89) as f32 - 44.0) / 44.0).collect();
        let dz: Vec<f32> = (0..n * rows).map(|i| ((i * 13 % 83) as f32 - 41.0) / 41.0).collect();
        [w, x, dz]
    }

    fn close(got: &[f32], want: &[f32], what: &str) {
        assert_eq!(got.len(), want.len());
        for (a, b) in got.iter().zip(want) {
            assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()), "{what}: {a} vs {b}");
        }
    }

    // Sizes cover single elements, tails of every tile and vector width, more
    // than one 128-row block of the backward product, and the paper's layers.
    const SIZES: &[(usize, usize, usize)] =
        &[(1, 1, 1), (9, 13, 5), (17, 24, 3), (4, 480, 7), (33, 31, 16), (300, 70, 6), (131, 129, 2), (4096, 512, 16)];

    #[test]
    fn kernels_match_the_general_product() {
        for &(rows, cols, n) in SIZES {
            let [w, x, dz] = operands(rows, cols, n);
            let what = format!("{rows}x{cols}x{n}");
            let (mut z, mut z_ref) = (vec![f32::NAN; n * rows], vec![0.0; n * rows]);
            forward(&w, rows, cols, &x, n, &mut z);
            gemm(M::new(&x, n, cols), M::new(&w, rows, cols).t(), 0.0, &mut z_ref);
            close(&z, &z_ref, &format!("forward {what}"));
            let (mut dx, mut dx_ref) = (vec![f32::NAN; n * cols], vec![0.0; n * cols]);
            backward_input(&w, rows, cols, &dz, n, &mut dx);
            gemm(M::new(&dz, n, rows), M::new(&w, rows, cols), 0.0, &mut dx_ref);
            close(&dx, &dx_ref, &format!("backward {what}"));
            let (mut dw, mut dw_ref) = (vec![f32::NAN; rows * cols], vec![0.0; rows * cols]);
            weight_grad(&dz, rows, &x, cols, n, &mut dw);
            gemm(M::new(&dz, n, rows).t(), M::new(&x, n, cols), 0.0, &mut dw_ref);
            close(&dw, &dw_ref, &format!("weight gradient {what}"));
        }
    }

    /// The AVX2 kernels, which machines without AVX-512 run.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_kernels_match_the_general_product() {
        if !x86::available() {
            eprintln!("skipped: no AVX2/FMA on this CPU");
            return;
        }
        for &(rows, cols, n) in SIZES {
            let [w, x, dz] = operands(rows, cols, n);
            let (mut z, mut z_ref) = (vec![f32::NAN; n * rows], vec![0.0; n * rows]);
            // SAFETY: features detected; buffers sized as the kernels require.
            unsafe { x86::forward(w.as_ptr(), rows, cols, x.as_ptr(), n, z.as_mut_ptr()) };
            gemm(M::new(&x, n, cols), M::new(&w, rows, cols).t(), 0.0, &mut z_ref);
            close(&z, &z_ref, "avx2 forward");
            let (mut dx, mut dx_ref) = (vec![f32::NAN; n * cols], vec![0.0; n * cols]);
            // SAFETY: as above.
            unsafe { x86::backward_input(w.as_ptr(), rows, cols, dz.as_ptr(), n, dx.as_mut_ptr()) };
            gemm(M::new(&dz, n, rows), M::new(&w, rows, cols), 0.0, &mut dx_ref);
            close(&dx, &dx_ref, "avx2 backward");
        }
    }
}
