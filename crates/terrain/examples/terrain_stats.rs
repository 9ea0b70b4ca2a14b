//! Prints each built-in terrain's size, relief and steepest slope (the figures in docs/terrain.md).

use terrain::{BuiltIn, Terrain};

fn main() {
    for which in BuiltIn::ALL {
        let t = Terrain::built_in(which);
        let (lo, hi) = t.height_range_m();
        let mut steepest = 0.0_f32;
        for j in 0..t.depth() {
            for i in 0..t.width() {
                steepest = steepest.max(t.vertex_normal(i, j).y.acos().to_degrees());
            }
        }
        println!(
            "{:6} {:4} × {:4} samples, {:5.1} m square, spacing {:.3} m, heights {lo:.3}..{hi:.3} m, steepest {steepest:.1}°",
            which.name(),
            t.width(),
            t.depth(),
            t.extent_m(),
            t.spacing().x
        );
    }
}
