//! A height field drawn as the ground: the plain-data description the
//! renderer takes ([`HeightField`], no dependency on the `terrain` crate),
//! the triangle mesh built from it once ([`TerrainMesh`]) and its GPU
//! buffers.
//!
//! Mapping (the terrain crate's, docs/terrain.md): sample `(i, j)` of a
//! `width × depth` grid lies at `x = −extent/2 + i·extent/(width−1)`,
//! `z = −extent/2 + j·extent/(depth−1)`; outside the square the edge value
//! holds, which the mesh shows as a skirt reaching [`SKIRT_M`] beyond the
//! edge.

use glam::Vec3;
use wgpu::util::DeviceExt;

/// At most this many vertices (grid and skirt) are uploaded: a field with
/// more samples is drawn from every `stride`-th sample. 2²⁰ vertices are
/// 24 MB of vertices and about as much of indices; a 4097² heightmap is
/// drawn from a 821² grid.
pub const MAX_TERRAIN_VERTICES: usize = 1 << 20;

/// How far beyond the square the edge heights are drawn (m): past the far
/// fog, so the ground never visibly ends.
pub const SKIRT_M: f32 = 250.0;

/// Row-major heights over a square centred at the origin (metres, +Y up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeightField<'a> {
    /// Samples along x (columns).
    pub width: usize,
    /// Samples along z (rows).
    pub depth: usize,
    /// Side of the covered square, metres.
    pub extent_m: f32,
    /// `width × depth` heights, row `j` at `j * width`.
    pub heights_m: &'a [f32],
}

impl HeightField<'_> {
    /// Checks what the mesh builder relies on; the message says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let (w, d) = (self.width, self.depth);
        if w < 2 || d < 2 {
            return Err(format!("a {w} × {d} height field: at least 2 × 2 samples are needed"));
        }
        if w.checked_mul(d) != Some(self.heights_m.len()) {
            return Err(format!("{} heights for a {w} × {d} height field", self.heights_m.len()));
        }
        if !(self.extent_m.is_finite() && self.extent_m > 0.0) {
            return Err(format!("height field extent {} m: expected a positive, finite size", self.extent_m));
        }
        if let Some(k) = self.heights_m.iter().position(|h| !h.is_finite()) {
            return Err(format!("height {k} of the height field is {}", self.heights_m[k]));
        }
        Ok(())
    }
}

/// One terrain vertex (`shaders/terrain.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct TerrainVertex {
    pub position: [f32; 3],
    /// Unit normal from central differences over the drawn samples.
    pub normal: [f32; 3],
}

/// The triangles of a height field: the (possibly decimated) grid, then a
/// skirt around it. Triangles wind counter-clockwise seen from above.
#[derive(Clone, Debug, PartialEq)]
pub struct TerrainMesh {
    pub vertices: Vec<TerrainVertex>,
    pub indices: Vec<u32>,
    /// Every `stride`-th sample is drawn (1: all of them); the last row and
    /// column always are.
    pub stride: usize,
    /// Drawn samples along x and z.
    pub grid: (usize, usize),
}

/// The sample indices drawn along one axis of `n` samples.
fn axis_samples(n: usize, stride: usize) -> impl Iterator<Item = usize> + Clone {
    (0..n - 1).step_by(stride).chain(std::iter::once(n - 1))
}

fn axis_len(n: usize, stride: usize) -> usize {
    (n - 1).div_ceil(stride) + 1
}

/// Grid, two vertices per skirt sample on four edges, four per corner.
fn vertex_count(w: usize, d: usize, stride: usize) -> usize {
    let (nx, nz) = (axis_len(w, stride), axis_len(d, stride));
    nx * nz + 4 * (nx + nz) + 16
}

impl TerrainMesh {
    /// Builds the mesh of `field` with at most `max_vertices` vertices (the
    /// fewest a mesh can have, 36 for a 2 × 2 field, are always used).
    pub fn build(field: &HeightField, max_vertices: usize) -> Result<TerrainMesh, String> {
        field.validate()?;
        let (w, d) = (field.width, field.depth);
        // The smallest stride that fits (the count never grows with the stride).
        let fits = |s: usize| vertex_count(w, d, s) <= max_vertices;
        let top = w.max(d) - 1;
        let stride = if fits(1) || !fits(top) {
            if fits(1) { 1 } else { top }
        } else {
            let (mut lo, mut hi) = (1, top);
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if fits(mid) { hi = mid } else { lo = mid }
            }
            hi
        };

        let half = 0.5 * field.extent_m;
        let dx = field.extent_m / (w - 1) as f32;
        let dz = field.extent_m / (d - 1) as f32;
        let xs: Vec<f32> = axis_samples(w, stride).map(|i| -half + i as f32 * dx).collect();
        let zs: Vec<f32> = axis_samples(d, stride).map(|j| -half + j as f32 * dz).collect();
        let (nx, nz) = (xs.len(), zs.len());
        let mut heights = Vec::with_capacity(nx * nz);
        for j in axis_samples(d, stride) {
            heights.extend(axis_samples(w, stride).map(|i| field.heights_m[j * w + i]));
        }
        let h = |a: usize, b: usize| heights[b * nx + a];
        // Slope between the drawn neighbours (one-sided at the edges), so the
        // shading matches the triangles actually drawn.
        let slope = |coords: &[f32], at: &dyn Fn(usize) -> f32, k: usize| {
            let (k0, k1) = (k.saturating_sub(1), (k + 1).min(coords.len() - 1));
            (at(k1) - at(k0)) / (coords[k1] - coords[k0])
        };

        let mut vertices = Vec::with_capacity(vertex_count(w, d, stride));
        for b in 0..nz {
            for a in 0..nx {
                let ddx = slope(&xs, &|k| h(k, b), a);
                let ddz = slope(&zs, &|k| h(a, k), b);
                let n = Vec3::new(-ddx, 1.0, -ddz).normalize();
                vertices.push(TerrainVertex { position: [xs[a], h(a, b), zs[b]], normal: n.to_array() });
            }
        }
        let mut indices = Vec::with_capacity(6 * ((nx - 1) * (nz - 1) + 2 * (nx + nz) + 4));
        for b in 0..nz - 1 {
            for a in 0..nx - 1 {
                let i00 = (b * nx + a) as u32;
                quad(&mut indices, i00, i00 + 1, i00 + nx as u32, i00 + nx as u32 + 1);
            }
        }

        // Skirt: each edge's heights continued outwards (the edge value
        // holds), shaded by the slope along the edge only.
        let far = half + SKIRT_M;
        let mut strip = |along_x: bool, edge: usize, outward: f32| {
            let base = vertices.len() as u32;
            let n_along = if along_x { nx } else { nz };
            for k in 0..n_along {
                let (x, z, y, n) = if along_x {
                    let y = h(k, edge);
                    let n = Vec3::new(-slope(&xs, &|m| h(m, edge), k), 1.0, 0.0).normalize();
                    (xs[k], zs[edge], y, n)
                } else {
                    let y = h(edge, k);
                    let n = Vec3::new(0.0, 1.0, -slope(&zs, &|m| h(edge, m), k)).normalize();
                    (xs[edge], zs[k], y, n)
                };
                let out = if along_x { [x, y, outward * far] } else { [outward * far, y, z] };
                vertices.push(TerrainVertex { position: [x, y, z], normal: n.to_array() });
                vertices.push(TerrainVertex { position: out, normal: n.to_array() });
            }
            for k in 0..n_along as u32 - 1 {
                let (inner, outer, inner1, outer1) =
                    (base + 2 * k, base + 2 * k + 1, base + 2 * k + 2, base + 2 * k + 3);
                // Order the quad's corners by increasing x, then z, as `quad` expects.
                match (along_x, outward < 0.0) {
                    (true, true) => quad(&mut indices, outer, outer1, inner, inner1),
                    (true, false) => quad(&mut indices, inner, inner1, outer, outer1),
                    (false, true) => quad(&mut indices, outer, inner, outer1, inner1),
                    (false, false) => quad(&mut indices, inner, outer, inner1, outer1),
                }
            }
        };
        strip(true, 0, -1.0);
        strip(true, nz - 1, 1.0);
        strip(false, 0, -1.0);
        strip(false, nx - 1, 1.0);
        for (a, b, sx, sz) in
            [(0, 0, -1.0, -1.0), (nx - 1, 0, 1.0, -1.0), (0, nz - 1, -1.0, 1.0), (nx - 1, nz - 1, 1.0, 1.0)]
        {
            let (x, y, z) = (xs[a], h(a, b), zs[b]);
            let (fx, fz) = (sx * far, sz * far);
            let base = vertices.len() as u32;
            let up = [0.0, 1.0, 0.0];
            // Corners ordered by increasing x, then z.
            let (x0, x1) = if sx < 0.0 { (fx, x) } else { (x, fx) };
            let (z0, z1) = if sz < 0.0 { (fz, z) } else { (z, fz) };
            for (cx, cz) in [(x0, z0), (x1, z0), (x0, z1), (x1, z1)] {
                vertices.push(TerrainVertex { position: [cx, y, cz], normal: up });
            }
            quad(&mut indices, base, base + 1, base + 2, base + 3);
        }
        debug_assert_eq!(vertices.len(), vertex_count(w, d, stride));
        Ok(TerrainMesh { vertices, indices, stride, grid: (nx, nz) })
    }
}

/// Two triangles over corners `x0z0, x1z0, x0z1, x1z1`, counter-clockwise
/// seen from above (+y): (x0z0, x0z1, x1z0) and (x1z0, x0z1, x1z1).
fn quad(indices: &mut Vec<u32>, i00: u32, i10: u32, i01: u32, i11: u32) {
    indices.extend_from_slice(&[i00, i01, i10, i10, i01, i11]);
}

const TERRAIN_ATTRIBUTES: [wgpu::VertexAttribute; 2] = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];

pub(crate) fn terrain_vertex_layout() -> wgpu::VertexBufferLayout<'static> {
    wgpu::VertexBufferLayout {
        array_stride: size_of::<TerrainVertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &TERRAIN_ATTRIBUTES,
    }
}

/// A terrain mesh uploaded once.
pub(crate) struct GpuTerrain {
    pub vertices: wgpu::Buffer,
    pub indices: wgpu::Buffer,
    pub index_count: u32,
}

impl GpuTerrain {
    pub fn new(device: &wgpu::Device, mesh: &TerrainMesh) -> GpuTerrain {
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("terrain vertices"),
            contents: bytemuck::cast_slice(&mesh.vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("terrain indices"),
            contents: bytemuck::cast_slice(&mesh.indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        GpuTerrain { vertices, indices, index_count: mesh.indices.len() as u32 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(width: usize, depth: usize, extent_m: f32, heights_m: &[f32]) -> HeightField<'_> {
        HeightField { width, depth, extent_m, heights_m }
    }

    fn triangle_normal(m: &TerrainMesh, t: &[u32]) -> Vec3 {
        let p = |k: usize| Vec3::from(m.vertices[t[k] as usize].position);
        (p(1) - p(0)).cross(p(2) - p(0))
    }

    #[test]
    fn a_full_resolution_grid_has_every_sample_where_the_mapping_says() {
        let heights: Vec<f32> = (0..5 * 3).map(|k| k as f32 * 0.1).collect();
        let m = TerrainMesh::build(&field(5, 3, 4.0, &heights), MAX_TERRAIN_VERTICES).unwrap();
        assert_eq!((m.stride, m.grid), (1, (5, 3)));
        assert_eq!(m.vertices.len(), 5 * 3 + 4 * (5 + 3) + 16);
        // Grid: 4 × 2 quads; skirt: (5 − 1) × 2 + (3 − 1) × 2 quads; 4 corners.
        assert_eq!(m.indices.len(), 6 * (4 * 2 + 12 + 4));
        assert!(m.indices.iter().all(|&i| (i as usize) < m.vertices.len()));
        // Column i at x = −2 + i, row j at z = −2 + 2j.
        assert_eq!(m.vertices[0].position, [-2.0, 0.0, -2.0]);
        assert_eq!(m.vertices[4].position, [2.0, 0.4, -2.0]);
        assert_eq!(m.vertices[7].position, [0.0, heights[7], 0.0]);
        assert_eq!(m.vertices[14].position, [2.0, heights[14], 2.0]);
    }

    #[test]
    fn a_tilted_plane_has_its_normal_everywhere_and_every_triangle_faces_up() {
        // h = 0.5·x + 0.25·z + 1 over 6 m, 7 × 4 samples.
        let (w, d, e) = (7, 4, 6.0_f32);
        let heights: Vec<f32> = (0..w * d)
            .map(|k| {
                let (x, z) = (-3.0 + (k % w) as f32 * e / 6.0, -3.0 + (k / w) as f32 * e / 3.0);
                0.5 * x + 0.25 * z + 1.0
            })
            .collect();
        let m = TerrainMesh::build(&field(w, d, e, &heights), MAX_TERRAIN_VERTICES).unwrap();
        let expected = Vec3::new(-0.5, 1.0, -0.25).normalize();
        for v in &m.vertices[..w * d] {
            assert!(Vec3::from(v.normal).abs_diff_eq(expected, 1e-5), "{v:?}");
        }
        for t in m.indices.chunks(3) {
            let n = triangle_normal(&m, t);
            assert!(n.y > 0.0, "triangle {t:?} faces down: {n}");
        }
        // The skirt continues the edge: the far vertex of the first strip
        // lies 250 m out at the height of its edge sample.
        let skirt = &m.vertices[w * d..];
        assert_eq!(skirt[1].position, [-3.0, heights[0], -3.0 - SKIRT_M]);
        assert!(m.vertices.iter().all(|v| (Vec3::from(v.normal).length() - 1.0).abs() < 1e-5));
    }

    #[test]
    fn a_flat_field_points_up() {
        let m = TerrainMesh::build(&field(2, 2, 1.0, &[0.3; 4]), MAX_TERRAIN_VERTICES).unwrap();
        assert_eq!(m.vertices.len(), 36);
        assert!(m.vertices.iter().all(|v| v.normal == [0.0, 1.0, 0.0] && v.position[1] == 0.3));
        assert!(m.indices.chunks(3).all(|t| triangle_normal(&m, t).y > 0.0));
    }

    #[test]
    fn a_huge_field_is_decimated_within_the_budget_keeping_its_edges() {
        let side = 4097;
        let heights: Vec<f32> = (0..side * side).map(|k| ((k % side) as f32 * 0.01).sin()).collect();
        let f = field(side, side, 41.0, &heights);
        let m = TerrainMesh::build(&f, MAX_TERRAIN_VERTICES).unwrap();
        assert!(m.vertices.len() <= MAX_TERRAIN_VERTICES, "{} vertices", m.vertices.len());
        assert!(m.stride > 1);
        // The smallest stride that fits: one less would not.
        assert!(vertex_count(side, side, m.stride - 1) > MAX_TERRAIN_VERTICES);
        assert_eq!(m.grid.0, (side - 1).div_ceil(m.stride) + 1);
        let (nx, nz) = m.grid;
        let last = m.vertices[nx * nz - 1].position;
        assert_eq!(last, [20.5, heights[side * side - 1], 20.5], "the last sample is always drawn");
        let second = m.vertices[1].position;
        assert!((second[0] - (-20.5 + m.stride as f32 * 41.0 / 4096.0)).abs() < 1e-4);
        // A tighter budget makes a coarser grid, still within it.
        let small = TerrainMesh::build(&f, 10_000).unwrap();
        assert!(small.vertices.len() <= 10_000 && small.stride > m.stride);
    }

    #[test]
    fn bad_fields_are_errors_that_say_why() {
        let cases: [(HeightField, &str); 5] = [
            (field(1, 4, 1.0, &[0.0; 4]), "at least 2 × 2"),
            (field(2, 2, 1.0, &[0.0; 3]), "3 heights"),
            (field(2, 2, 0.0, &[0.0; 4]), "extent 0"),
            (field(2, 2, f32::NAN, &[0.0; 4]), "extent NaN"),
            (field(2, 2, 1.0, &[0.0, 0.0, f32::INFINITY, 0.0]), "height 2"),
        ];
        for (f, what) in cases {
            let err = TerrainMesh::build(&f, MAX_TERRAIN_VERTICES).unwrap_err();
            assert!(err.contains(what), "{err}");
        }
        // A size whose product overflows is caught before anything is read.
        let err = field(usize::MAX, 2, 1.0, &[0.0; 4]).validate().unwrap_err();
        assert!(err.contains("4 heights"), "{err}");
    }
}
