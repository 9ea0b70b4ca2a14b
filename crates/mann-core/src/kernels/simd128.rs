//! The `wasm32` SIMD128 matrix kernel ([`Kernel::Simd128`](crate::Kernel::Simd128)):
//! the packed panels of [`super::PackedMatrix`] (4 rows × chunks of 8
//! columns) multiplied with 128-bit `f32x4` lanes, for the network in a
//! web page.
//!
//! WebAssembly has no run-time feature detection: this module is compiled
//! only when the whole binary is (`-C target-feature=+simd128`), and a
//! module that uses instructions the engine lacks fails to load, before
//! any of it runs. Nor has it a fused multiply-add (relaxed SIMD's is not
//! deterministic) or an f16 conversion: products are a multiply then an
//! add, as in the portable loop, and f16 weights are widened with integer
//! lane operations (exactly, [`widen4`]).

use std::arch::wasm32::*;

use half::f16;

use super::{CHUNK, PANEL, Product};

/// f32 weights of one widened f16 panel (see [`multiply`]): 16 KB, panels
/// of up to 1024 columns.
const TILE: usize = PANEL * 1024;

/// A weight type the kernel reads 8 at a time as two `f32x4`.
pub(super) trait Lanes: Copy {
    /// Whether the weights are f16 (and widening a panel once pays).
    const HALF: bool;
    fn load8(w: &[Self; CHUNK]) -> [v128; 2];
    /// `dst[i] = src[i]` as f32 (only called for f16 weights).
    fn widen_into(src: &[Self], dst: &mut [f32]);
}

impl Lanes for f32 {
    const HALF: bool = false;
    #[inline(always)]
    fn load8(w: &[f32; CHUNK]) -> [v128; 2] {
        [load4(&w[..4]), load4(&w[4..])]
    }
    fn widen_into(src: &[f32], dst: &mut [f32]) {
        dst.copy_from_slice(src);
    }
}

impl Lanes for f16 {
    const HALF: bool = true;
    #[inline(always)]
    fn load8(w: &[f16; CHUNK]) -> [v128; 2] {
        // SAFETY: 8 f16 (`repr(transparent)` u16) are the 16 bytes read;
        // wasm loads need no alignment.
        let h = unsafe { v128_load(w.as_ptr().cast()) };
        [widen4(i32x4_extend_low_i16x8(h)), widen4(i32x4_extend_high_i16x8(h))]
    }
    fn widen_into(src: &[f16], dst: &mut [f32]) {
        for (s, d) in src.chunks_exact(CHUNK).zip(dst.chunks_exact_mut(CHUNK)) {
            let [lo, hi] = Self::load8(s.try_into().expect("a chunk of 8"));
            store4(&mut d[..4], lo);
            store4(&mut d[4..], hi);
        }
    }
}

/// 4 f32 from `v[..4]`.
#[inline(always)]
fn load4(v: &[f32]) -> v128 {
    let v: &[f32; 4] = v[..4].try_into().expect("4 values");
    // SAFETY: the 16 bytes read are the array's; wasm loads need no alignment.
    unsafe { v128_load(v.as_ptr().cast()) }
}

/// `v` into `out[..4]`.
#[inline(always)]
fn store4(out: &mut [f32], v: v128) {
    let out: &mut [f32; 4] = (&mut out[..4]).try_into().expect("4 values");
    // SAFETY: the 16 bytes written are the array's; wasm stores need no alignment.
    unsafe { v128_store(out.as_mut_ptr().cast(), v) }
}

/// Four f16 (their bits sign-extended into i32 lanes) as f32, exactly,
/// zeros, subnormals, infinities and NaNs included: shifted left by 13, the
/// sign lands on f32's and the exponent and mantissa bits in f32 position
/// are the magnitude × 2⁻¹¹², which a multiplication by 2¹¹² restores
/// without rounding (f16 subnormals become f32 normals; wasm keeps
/// subnormals). Exponent 31 (infinity, NaN) scales to 2¹⁶ or more, above
/// every finite f16, and gets f32's exponent 255 instead.
#[inline(always)]
pub(super) fn widen4(h: v128) -> v128 {
    let bits = v128_and(i32x4_shl(h, 13), u32x4_splat(0x8fff_e000));
    let scaled = f32x4_mul(bits, f32x4_splat(f32::from_bits((127 + 112) << 23)));
    let inf_nan = v128_and(f32x4_ge(f32x4_abs(scaled), f32x4_splat(65536.0)), u32x4_splat(0x7f80_0000));
    v128_or(scaled, inf_nan)
}

/// The 4 lane sums of `a[0..4]`, as one vector (row r in lane r).
#[inline(always)]
fn reduce4(a: [v128; PANEL]) -> v128 {
    // t01 = [a0₀+a0₂, a1₀+a1₂, a0₁+a0₃, a1₁+a1₃], t23 likewise for a2, a3.
    let t01 = f32x4_add(i32x4_shuffle::<0, 4, 1, 5>(a[0], a[1]), i32x4_shuffle::<2, 6, 3, 7>(a[0], a[1]));
    let t23 = f32x4_add(i32x4_shuffle::<0, 4, 1, 5>(a[2], a[3]), i32x4_shuffle::<2, 6, 3, 7>(a[2], a[3]));
    f32x4_add(i32x4_shuffle::<0, 1, 4, 5>(t01, t23), i32x4_shuffle::<2, 3, 6, 7>(t01, t23))
}

/// `z[c * z_stride + r] = dot(x[c * cols ..][..cols], w[r])` for `chars`
/// inputs and every padded row `r < rows` of the packed `w` (`rows × cols`
/// values).
/// Characters go two at a time over each panel (8 accumulators, 4 inputs
/// and 2 weights: the 16 vector registers engines map `v128` to on
/// x86-64); a batch over f16 weights widens each panel once, into a tile,
/// for all its characters.
pub(super) fn multiply<T: Lanes>(w: &[T], x: &[f32], z: &mut [f32], p: Product) {
    let Product { rows: rp, cols: cp, chars, z_stride } = p;
    assert!(w.len() >= rp * cp && x.len() >= chars * cp, "kernel buffers too small");
    let panel = PANEL * cp;
    if T::HALF && chars > 2 && panel <= TILE {
        let mut tile = [0.0f32; TILE];
        for p in 0..rp / PANEL {
            T::widen_into(&w[p * panel..][..panel], &mut tile[..panel]);
            characters(&tile[..panel], cp, x, chars, z, z_stride, p);
        }
    } else {
        for p in 0..rp / PANEL {
            characters(&w[p * panel..][..panel], cp, x, chars, z, z_stride, p);
        }
    }
}

/// Every character over panel `p` (its weights `wp`).
fn characters<T: Lanes>(wp: &[T], cp: usize, x: &[f32], chars: usize, z: &mut [f32], z_stride: usize, p: usize) {
    let mut c = 0;
    while c < chars {
        let (xc, zc) = (&x[c * cp..], &mut z[c * z_stride + p * PANEL..]);
        if chars - c >= 2 {
            panel::<2, T>(wp, cp, xc, zc, z_stride);
            c += 2;
        } else {
            panel::<1, T>(wp, cp, xc, zc, z_stride);
            c += 1;
        }
    }
}

/// C characters (inputs `x[c * cp ..]`) × one panel of 4 rows over all its
/// chunks, into `z[c * z_stride ..][..4]`. Per row, lane-wise sums of
/// `x·w` over the chunk's two halves, then the 4 lanes (a sum of `cp` products
/// in fewer than `cp` roundings deep: within the tests' bound).
// The accumulators are indexed [character][row] from two loops; iterators would hide that layout.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn panel<const C: usize, T: Lanes>(wp: &[T], cp: usize, x: &[f32], z: &mut [f32], z_stride: usize) {
    let mut acc = [[f32x4_splat(0.0); PANEL]; C];
    for (j, block) in wp[..PANEL * cp].chunks_exact(PANEL * CHUNK).enumerate() {
        let mut xv = [[f32x4_splat(0.0); 2]; C];
        for c in 0..C {
            let xs = &x[c * cp + j * CHUNK..][..CHUNK];
            xv[c] = [load4(&xs[..4]), load4(&xs[4..])];
        }
        for r in 0..PANEL {
            let [w0, w1] = T::load8(block[r * CHUNK..][..CHUNK].try_into().expect("a chunk of 8"));
            for c in 0..C {
                let dot = f32x4_add(f32x4_mul(xv[c][0], w0), f32x4_mul(xv[c][1], w1));
                acc[c][r] = f32x4_add(acc[c][r], dot);
            }
        }
    }
    for c in 0..C {
        store4(&mut z[c * z_stride..], reduce4(acc[c]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every one of the 65536 f16 values widens to `half`'s f32 (NaNs to a NaN).
    #[test]
    fn widening_is_exact_for_every_f16() {
        for base in (0..=u16::MAX).step_by(4) {
            let bits = [base, base + 1, base + 2, base + 3];
            let mut out = [0.0f32; 4];
            let lanes = bits.map(|b| i32::from(b as i16));
            store4(&mut out, widen4(i32x4(lanes[0], lanes[1], lanes[2], lanes[3])));
            for (&b, &o) in bits.iter().zip(&out) {
                let want = f16::from_bits(b).to_f32();
                if want.is_nan() {
                    assert!(o.is_nan(), "{b:#06x}: {o} is not NaN");
                } else {
                    assert_eq!(o.to_bits(), want.to_bits(), "{b:#06x}: {o} vs {want}");
                }
            }
        }
    }
}
