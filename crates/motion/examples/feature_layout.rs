//! Print the `mann-2018` index tables of `docs/features.md` from the code's own layout.
use motion::features::{input_names, output_names};

fn main() {
    println!("### Input (480)\n\n| index | value |\n| ---: | --- |");
    for (i, n) in input_names().iter().enumerate() {
        println!("| {i} | `{n}` |");
    }
    println!("\n### Output (363)\n\n| index | value |\n| ---: | --- |");
    for (i, n) in output_names().iter().enumerate() {
        println!("| {i} | `{n}` |");
    }
}
