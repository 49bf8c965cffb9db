//! The paper's arm at its initial state: kinematics, mass matrix and gravity torques.
//!
//! `cargo run --release --example paper`
//!
//! (The braced simulation of the paper's section 4 replaces this once contacts and the
//! controller exist.)

use bracing::model::PAPER_INITIAL_Q;
use bracing::{Model, dynamics};

fn main() -> Result<(), bracing::Error> {
    let model = Model::paper_arm();
    let mut data = model.create_data();
    let q = PAPER_INITIAL_Q;
    println!(
        "paper arm: {} joints, points {:?}",
        model.dof(),
        model.point_names().collect::<Vec<_>>()
    );
    println!("q = {q:.4?} rad");
    for name in ["elbow", "hand"] {
        let id = model.point_id(name)?;
        let r = dynamics::point_position(&model, &mut data, &q, id)?;
        println!("{name:>5} at ({:.4}, {:.4}, {:.4}) m", r.x, r.y, r.z);
    }
    let m = dynamics::crba_with_armature(&model, &mut data, &q)?.clone();
    println!("M(q) + J_m (kg m^2):");
    for i in 0..model.dof() {
        let row: Vec<String> = m.row(i).iter().map(|v| format!("{v:9.5}")).collect();
        println!("  {}", row.join(" "));
    }
    let g = dynamics::gravity_torques(&model, &mut data, &q)?;
    println!("g(q) = {:.4?} N m", g.as_slice());
    Ok(())
}
