//! The `mpi` feature under `mpirun` (Open MPI): 2 and 3 processes write the same files as one,
//! byte for byte, in 2D and 3D and with an emitter, and the VTK frames in one piece per rank
//! with the same particles; DFSPH converges on 2 and 3; `eddy bench` prints each rank's share;
//! ranks that built different scenes stop with the reason instead of hanging; a world of one
//! behaves as the ordinary run. Built only with `--features mpi`; needs `mpirun` on the PATH.
#![cfg(feature = "mpi")]

use std::path::Path;
use std::process::{Command, Output};

use eddy::io::particles::{pvtu_pieces, ParticleFrame};

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// `mpirun -np N eddy ARGS…` in `dir`, as root too, more processes than cores allowed.
fn mpirun(np: usize, args: &[String], dir: &Path) -> Output {
    Command::new("mpirun")
        .args(["--oversubscribe", "-np", &np.to_string(), env!("CARGO_BIN_EXE_eddy")])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .current_dir(dir)
        .output()
        .expect("mpirun runs (install Open MPI: openmpi-bin)")
}

fn run_args(preset: &str, particles: usize, duration: f64, out: &str) -> Vec<String> {
    run_args_at(preset, &format!("particles.count={particles}"), duration, out)
}

/// [`run_args`] with the resolution `particles` sets (`particles.count=N` or
/// `particles.spacing=DX`).
fn run_args_at(preset: &str, particles: &str, duration: f64, out: &str) -> Vec<String> {
    [
        "run",
        "--preset",
        preset,
        "--out",
        out,
        "--quiet",
        "--threads",
        "1",
        "--set",
        particles,
        "--set",
        &format!("duration={duration}"),
        "--set",
        &format!("output.every={}", duration / 2.0),
        "--set",
        "output.formats=['vtk','csv']",
        "--set",
        "output.video=false",
    ]
    .map(String::from)
    .to_vec()
}

fn file(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()))
}

fn same_files(preset: &str, particles: &str, duration: f64) {
    let tmp = tempfile::tempdir().unwrap();
    let one = Command::new(env!("CARGO_BIN_EXE_eddy"))
        .args(run_args_at(preset, particles, duration, "one"))
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(one.status.success(), "{}", text(&one.stderr));
    for np in [2, 3] {
        let out = format!("np{np}");
        let split = mpirun(np, &run_args_at(preset, particles, duration, &out), tmp.path());
        assert!(split.status.success(), "{np} ranks: {}{}", text(&split.stdout), text(&split.stderr));
        let dir = tmp.path().join(&out);
        for name in ["final.vtu", "final.csv", "frames/frame_00001.csv"] {
            assert!(file(&tmp.path().join("one"), name) == file(&dir, name), "{preset}, {np} ranks: {name} differs");
        }
        // The VTK frame in one piece per rank, the same particles bit for bit.
        let pvtu = text(&file(&dir, "frames/frame_00001.pvtu"));
        let names = pvtu_pieces(&pvtu);
        assert_eq!(names.len(), np);
        let pieces: Vec<(ParticleFrame, Vec<u32>)> = names
            .iter()
            .map(|n| {
                let (piece, ids) = ParticleFrame::read_vtu_piece(&file(&dir.join("frames"), n)).unwrap();
                (piece, ids.unwrap())
            })
            .collect();
        let whole = ParticleFrame::read_vtu(&file(&tmp.path().join("one"), "frames/frame_00001.vtu")).unwrap();
        assert!(ParticleFrame::assemble(&pieces).unwrap() == whole, "{preset}, {np} ranks: the pieces differ");
        assert!(text(&file(&dir, "particles.pvd")).contains("frames/frame_00001.pvtu"));
        let summary: serde_json::Value = serde_json::from_slice(&file(&dir, "summary.json")).unwrap();
        assert_eq!(summary["ranks"].as_array().map(Vec::len), Some(np));
    }
}

#[test]
fn two_and_three_processes_write_the_single_process_files_2d() {
    same_files("dam-break-2d", "particles.count=2000", 0.1);
}

/// An emitter's jet into a pool: each process creates the particles of its own cells.
#[test]
fn two_and_three_processes_write_the_single_process_files_with_an_emitter() {
    same_files("fountain-2d", "particles.spacing=0.015", 0.2);
}

#[test]
fn two_and_three_processes_write_the_single_process_files_3d() {
    same_files("dam-break-3d", "particles.count=3000", 0.03);
}

#[test]
fn ranks_with_different_scenes_stop_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = env!("CARGO_BIN_EXE_eddy");
    let a = run_args("dam-break-2d", 500, 0.01, "x");
    let b = run_args("dam-break-2d", 800, 0.01, "x");
    let out = Command::new("mpirun")
        .args(["--oversubscribe", "-np", "1", exe])
        .args(&a)
        .arg(":")
        .args(["-np", "1", exe])
        .args(&b)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(err.contains("different scene") && err.contains("same file"), "{err}");
}

#[test]
fn a_world_of_one_is_the_ordinary_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = mpirun(1, &run_args("dam-break-2d", 500, 0.02, "solo"), tmp.path());
    assert!(out.status.success(), "{}", text(&out.stderr));
    let dir = tmp.path().join("solo");
    assert!(dir.join("checkpoint.bin").exists(), "the single-process loop, checkpoint and all");
    let summary: serde_json::Value = serde_json::from_slice(&file(&dir, "summary.json")).unwrap();
    assert!(summary.get("ranks").is_none());
}

#[test]
fn a_run_checkpointed_by_two_processes_resumes_on_three() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = Command::new(env!("CARGO_BIN_EXE_eddy"))
        .args(run_args("dam-break-2d", 1500, 0.1, "whole"))
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(whole.status.success(), "{}", text(&whole.stderr));
    let mut first = run_args("dam-break-2d", 1500, 0.05, "split");
    // The same frame times as the whole run's.
    let every = first.iter().position(|a| a.starts_with("output.every=")).unwrap();
    first[every] = "output.every=0.05".into();
    let out = mpirun(2, &first, tmp.path());
    assert!(out.status.success(), "{}", text(&out.stderr));
    let scene = tmp.path().join("split/scene.toml");
    let longer: Vec<String> = std::fs::read_to_string(&scene)
        .unwrap()
        .lines()
        .map(|l| if l.starts_with("duration") { "duration = 0.1".to_string() } else { l.to_string() })
        .collect();
    std::fs::write(&scene, longer.join("\n") + "\n").unwrap();
    let resume = ["resume", "split", "--threads", "1", "--quiet"].map(String::from);
    let out = mpirun(3, &resume, tmp.path());
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(file(&tmp.path().join("whole"), "final.vtu") == file(&tmp.path().join("split"), "final.vtu"));
}

#[test]
fn dfsph_on_two_and_three_processes_converges_every_step() {
    let tmp = tempfile::tempdir().unwrap();
    for np in [2, 3] {
        let out = format!("np{np}");
        let split = mpirun(np, &run_args("dam-break-dfsph-2d", 1500, 0.1, &out), tmp.path());
        assert!(split.status.success(), "{np} ranks: {}{}", text(&split.stdout), text(&split.stderr));
        let summary: serde_json::Value = serde_json::from_slice(&file(&tmp.path().join(&out), "summary.json")).unwrap();
        assert_eq!(summary["ranks"].as_array().map(Vec::len), Some(np));
        assert_eq!(summary["pressure_solver"]["unconverged_steps"], 0, "{summary}");
    }
}

#[test]
fn bench_under_mpirun_prints_each_ranks_share_from_rank_0() {
    let tmp = tempfile::tempdir().unwrap();
    let args = ["bench", "--scene", "dam3d", "--particles", "3000", "--steps", "5", "--threads", "1"].map(String::from);
    let out = mpirun(2, &args, tmp.path());
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert_eq!(stdout.lines().filter(|l| l.starts_with("RESULT ") && l.ends_with(" ranks=2")).count(), 1, "{stdout}");
    let ranks: Vec<&str> = stdout.lines().filter(|l| l.starts_with("RANK ")).collect();
    assert_eq!(ranks.len(), 2, "{stdout}");
    assert!(ranks.iter().all(|l| l.contains(" ghost_fraction=") && l.contains(" bytes_per_step=")), "{stdout}");
}
