//! Redraw a loss curve from the CSV that training writes beside a model:
//! `cargo run -p mann-train --example loss_plot -- assets/models/dog.loss.csv assets/models/dog.loss.png`
use std::path::PathBuf;

use mann_train::{EpochRecord, write_loss_png};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1).map(PathBuf::from);
    let (Some(csv), Some(png)) = (args.next(), args.next()) else {
        return Err("usage: loss_plot LOSS.csv OUT.png".into());
    };
    let text = std::fs::read_to_string(&csv).map_err(|e| format!("{}: {e}", csv.display()))?;
    let mut history = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let bad = || format!("{}: line {}: expected epoch,train_loss,validation_loss,…", csv.display(), n + 1);
        let f: Vec<&str> = line.split(',').collect();
        if f.len() < 6 {
            return Err(bad().into());
        }
        let num = |i: usize| f[i].parse::<f64>().map_err(|_| bad());
        history.push(EpochRecord {
            epoch: f[0].parse().map_err(|_| bad())?,
            train_loss: num(1)?,
            validation_loss: if f[2].is_empty() { None } else { Some(num(2)?) },
            lr_multiplier: num(3)? as f32,
            seconds: num(4)?,
            samples_per_s: num(5)?,
        });
    }
    write_loss_png(&history, &png)?;
    eprintln!("wrote {} ({} epochs)", png.display(), history.len());
    Ok(())
}
