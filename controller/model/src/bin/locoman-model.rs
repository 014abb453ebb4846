//! `locoman-model`: inspect the robot model and print its dynamics for cross-checks.

#![allow(non_snake_case)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use locoman_description::Description;
use locoman_model::{
    center_of_mass, forward_kinematics, frame_jacobian, frame_pose, update, Data, Model,
};
use nalgebra::Matrix6xX;
use serde_json::{json, Value};

const CONVENTIONS: &str = "\
Conventions (for cross-checks against Pinocchio or MuJoCo):
  q (nq = 7 + joints): base position p_WB in the world [m]; base orientation quaternion in the
      order (w, x, y, z), rotating base-frame vectors into the world; joint angles [rad] in
      body order (= the 18-entry LCM joint order: legs FR, FL, RR, RL × hip, thigh, calf; right
      arm j1..j3; left arm j1..j3).
  v (nv = 6 + joints): base linear velocity of the base origin in the WORLD frame [m/s]; base
      angular velocity in the BASE frame [rad/s]; joint rates [rad/s]. This is MuJoCo's
      free-joint qvel. (Pinocchio's free-flyer v is (R_WBᵀ v_W, ω_B) instead.)
  Generalized forces are dual to v: A v̇ + b + g = τ (base force in world axes, base torque
      about the base origin in base axes).
  Jacobians are world-aligned: rows 0..2 give the frame origin's velocity in the world, rows
      3..5 its angular velocity in the world. Gravity is (0, 0, -9.81) m/s².";

/// Inspect the robot model and print its dynamics for cross-checks.
#[derive(Debug, Parser)]
#[command(name = "locoman-model", after_help = CONVENTIONS, arg_required_else_help = true)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Joints (index, name, type, limits), links and the bodies they belong to, total mass and
    /// centre of mass at the neutral configuration
    Summary {
        /// The robot description
        urdf: PathBuf,
    },
    /// JSON with `mass_matrix` (nv × nv, as a list of rows), `bias` (b + g), `gravity` (g), and
    /// for every frame named *_foot or *_gripper its `position` and 6 × nv `jacobian` (as a list
    /// of rows)
    #[command(after_help = CONVENTIONS)]
    Dynamics {
        /// The robot description
        urdf: PathBuf,
        /// The configuration q, nq numbers (separated by spaces or commas)
        #[arg(long = "q", value_name = "Q", num_args = 1.., required = true, allow_negative_numbers = true)]
        q: Vec<String>,
        /// The velocity v, nv numbers (separated by spaces or commas; default: all zero)
        #[arg(long = "v", value_name = "V", num_args = 1.., allow_negative_numbers = true)]
        v: Option<Vec<String>>,
    },
}

/// The numbers of `--q` or `--v` (`what`), which may come as separate words or separated by
/// commas: exactly `n`, all finite.
fn numbers(words: &[String], n: usize, what: &str) -> Result<Vec<f64>, String> {
    let mut out = Vec::new();
    for word in words {
        for part in word.split(',').filter(|s| !s.trim().is_empty()) {
            out.push(
                part.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("{what}: `{part}` is not a number"))?,
            );
        }
    }
    if out.len() != n {
        return Err(format!("{what} needs {n} numbers, got {}", out.len()));
    }
    if out.iter().any(|x| !x.is_finite()) {
        return Err(format!("{what} contains a non-finite number"));
    }
    Ok(out)
}

fn load(path: &Path) -> Result<(Description, Model), String> {
    let desc = Description::from_file(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let model = Model::new(&desc);
    Ok((desc, model))
}

fn summary(path: &Path) -> Result<(), String> {
    let (desc, model) = load(path)?;
    println!(
        "robot {} — {} bodies, {} joints, nq = {}, nv = {}",
        desc.name,
        model.nbodies,
        model.nv - 6,
        model.nq,
        model.nv
    );
    println!("\njoints (velocity index = 6 + joint index):");
    println!(
        "{:>3}  {:24} {:9} {:>9} {:>9} {:>8} {:>8}",
        "#", "name", "type", "lower", "upper", "effort", "vel"
    );
    for b in &desc.bodies[1..] {
        let j = b
            .joint
            .as_ref()
            .expect("every body but the base has a joint");
        let a = j.axis;
        println!(
            "{:>3}  {:24} {:9} {:>9.4} {:>9.4} {:>8.3} {:>8.3}   axis ({}, {}, {})",
            j.message_index,
            j.name,
            "revolute",
            j.limits.lower,
            j.limits.upper,
            j.limits.effort,
            j.limits.velocity,
            a.x,
            a.y,
            a.z
        );
    }
    println!("\nlinks (frame → body):");
    for f in &desc.frames {
        println!("  {:24} on {}", f.name, desc.bodies[f.body].name);
    }
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, &model.neutral());
    let (m, c) = center_of_mass(&model, &data);
    println!("\ntotal mass {m:.6} kg; centre of mass at the neutral configuration ({:.6}, {:.6}, {:.6}) m, base frame", c.x, c.y, c.z);
    Ok(())
}

fn rows(m: impl Fn(usize, usize) -> f64, r: usize, c: usize) -> Value {
    Value::Array(
        (0..r)
            .map(|i| Value::from((0..c).map(|j| m(i, j)).collect::<Vec<f64>>()))
            .collect(),
    )
}

fn dynamics(path: &Path, q: &[String], v: Option<&[String]>) -> Result<(), String> {
    let (_, model) = load(path)?;
    let q = numbers(q, model.nq, "--q")?;
    let v = match v {
        Some(v) => numbers(v, model.nv, "--v")?,
        None => vec![0.0; model.nv],
    };
    let norm = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
    if (norm - 1.0).abs() > 1e-6 {
        return Err(format!(
            "the base quaternion q[3..7] must have unit norm (it has {norm})"
        ));
    }
    let mut data = Data::new(&model);
    update(&model, &mut data, &q, &v);
    let mut frames = serde_json::Map::new();
    let mut J = Matrix6xX::zeros(model.nv);
    for (k, f) in model.frames.iter().enumerate() {
        if !(f.name.ends_with("_foot") || f.name.ends_with("_gripper")) {
            continue;
        }
        let id = locoman_model::FrameId(k);
        let (_, p) = frame_pose(&model, &data, id);
        frame_jacobian(&model, &data, id, &mut J);
        frames.insert(
            f.name.clone(),
            json!({"position": [p.x, p.y, p.z], "jacobian": rows(|r, c| J[(r, c)], 6, model.nv)}),
        );
    }
    let out = json!({
        "nq": model.nq,
        "nv": model.nv,
        "mass_matrix": rows(|r, c| data.mass_matrix[(r, c)], model.nv, model.nv),
        "bias": data.bias.iter().copied().collect::<Vec<f64>>(),
        "gravity": data.gravity.iter().copied().collect::<Vec<f64>>(),
        "frames": frames,
    });
    println!("{out}");
    Ok(())
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Cmd::Summary { urdf } => summary(&urdf),
        Cmd::Dynamics { urdf, q, v } => dynamics(&urdf, &q, v.as_deref()),
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("locoman-model: {e}");
            ExitCode::FAILURE
        }
    }
}
