//! Builds the project dog and renders it from the front, side, top and
//! three-quarter view: `cargo run -p dog-asset --example dog_views -- OUT_DIR`.

use renderer::{Model, Snapshot, View};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    let skeleton = dog_asset::mann_standing_skeleton();
    let glb = dog_asset::make_dog_glb(&skeleton)?;
    std::fs::write(out.join("dog.glb"), &glb)?;
    let model = Model::from_slice(&glb, "dog.glb")?;
    eprintln!("{} triangles, {} vertices", model.triangle_count(), model.primitives[0].vertices.len());
    let mut snap = Snapshot::new(model, 960, 640)?;
    for (name, view) in
        [("front", View::Front), ("side", View::Side), ("top", View::Top), ("three-quarter", View::ThreeQuarter)]
    {
        snap.render_rest(view)?.save(out.join(format!("dog-{name}.png")))?;
    }
    Ok(())
}
