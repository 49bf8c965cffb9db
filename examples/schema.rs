//! Writes the JSON Schemas of the scenario, model and summary formats (`bracing::schema`).
//!
//! ```sh
//! cargo run --release --example schema            # writes docs/schema/*.schema.json
//! cargo run --release --example schema -- DIR     # writes them into DIR
//! ```
//!
//! `tests/schema.rs` fails when the files in `docs/schema/` differ from what this writes, and
//! `python/codegen/generate.py` turns `scenario.schema.json` and `summary.schema.json` into the
//! Python package's scenario and summary classes.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args_os()
        .nth(1)
        .map_or_else(|| PathBuf::from("docs/schema"), PathBuf::from);
    std::fs::create_dir_all(&dir)?;
    for (name, schema) in bracing::schema::schemas() {
        let path = dir.join(format!("{name}.schema.json"));
        bracing::model::write_text(&path, &bracing::schema::render(&schema))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
