//! The committed JSON Schemas (`docs/schema/*.schema.json`) are the ones the serde types give
//! now: the Python classes are generated from those files, so a stale file means stale Python.

use std::path::Path;

#[test]
fn committed_schemas_match_the_serde_types() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/schema");
    let mut stale = Vec::new();
    for (name, schema) in bracing::schema::schemas() {
        let path = dir.join(format!("{name}.schema.json"));
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        if committed != bracing::schema::render(&schema) {
            stale.push(path.display().to_string());
        }
    }
    assert!(
        stale.is_empty(),
        "stale schema files {stale:?}: run `cargo run --release --example schema` and \
         `python python/codegen/generate.py`, and commit the result"
    );
}

#[test]
fn every_schema_names_its_root_type() {
    for (name, schema) in bracing::schema::schemas() {
        let title = schema.as_value().get("title").and_then(|t| t.as_str());
        let expected = match name {
            "scenario" => "Scenario",
            "model" => "ModelSpec",
            _ => "Summary",
        };
        assert_eq!(title, Some(expected), "{name}");
    }
}
