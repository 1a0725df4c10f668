//! One harness for the binary tests: run `handover` with arguments, capture everything.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The result of one run of the binary.
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// The repository root (where `missions/` is).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A file under the repository root.
pub fn at(rel: &str) -> PathBuf {
    root().join(rel)
}

/// Runs `handover ARGS` from the repository root.
pub fn handover<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Run {
    handover_with_env(args, &[])
}

/// Runs `handover ARGS` from the repository root with environment variables `env` set.
pub fn handover_with_env<S: AsRef<std::ffi::OsStr>>(args: &[S], env: &[(&str, &str)]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(args)
        .envs(env.iter().copied())
        .current_dir(root())
        .output()
        .expect("the handover binary runs");
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs `handover demo ARGS`; once the plan is being flown (its stderr says "mission time
/// 0"), calls `during` with the process id, then waits for the end.
pub fn demo_while_flying(args: &[&str], during: impl FnOnce(u32)) -> Run {
    demo_while_flying_saying(args, |pid, _| during(pid))
}

/// As [`demo_while_flying`], `during` also given what the demo said on stderr until then (the
/// ports it bound, for one).
pub fn demo_while_flying_saying(args: &[&str], during: impl FnOnce(u32, &str)) -> Run {
    use std::io::{BufRead, Read};
    let mut child = Command::new(env!("CARGO_BIN_EXE_handover"))
        .arg("demo")
        .args(args)
        .current_dir(root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the handover binary runs");
    let stderr = child.stderr.take().expect("piped stderr");
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in std::io::BufReader::new(stderr).lines() {
            let line = line.expect("utf-8 stderr");
            let started = line.contains("mission time 0");
            all.push_str(&line);
            all.push('\n');
            if started {
                let _ = tx.send(all.clone());
            }
        }
        all
    });
    let said = rx
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("the plan starts");
    during(child.id(), &said);
    let mut stdout = String::new();
    child
        .stdout
        .take()
        .expect("piped stdout")
        .read_to_string(&mut stdout)
        .expect("utf-8 stdout");
    let status = child.wait().expect("the demo ends");
    Run {
        code: status.code().unwrap_or(-1),
        stdout,
        stderr: reader.join().expect("the stderr reader"),
    }
}

/// Sends signal `sig` (`INT`, `KILL`) to process `pid` with `kill`.
pub fn signal(pid: u32, sig: &str) {
    let sent = Command::new("kill")
        .args([&format!("-{sig}"), &pid.to_string()])
        .status()
        .expect("kill runs");
    assert!(sent.success(), "kill -{sig} {pid}");
}

/// Writes `text` to a fresh temporary file named `name` and returns its directory and path.
pub fn temp_file(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join(name);
    std::fs::write(&path, text).expect("write temp file");
    (dir, path)
}

/// Every mission in `missions/`, sorted.
pub fn missions() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(at("missions"))
        .expect("missions/ exists")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

/// The rest of the first line of `text` that starts with `prefix`; panics with the text when
/// no line does.
pub fn line_after<'a>(text: &'a str, prefix: &str) -> &'a str {
    text.lines()
        .find_map(|l| l.strip_prefix(prefix))
        .unwrap_or_else(|| panic!("no line starts with {prefix:?} in\n{text}"))
}

/// Asserts that `haystack` contains `needle`, printing both when it does not.
pub fn assert_contains(haystack: &str, needle: &str) {
    assert!(
        haystack.contains(needle),
        "expected to find\n  {needle}\nin\n{haystack}"
    );
}

/// The path as a string argument.
pub fn arg(p: &Path) -> String {
    p.display().to_string()
}

/// Whether this run is CI: `CI` set to anything but empty, `0` or `false`. In CI nothing
/// skips: whatever a test would skip fails it instead.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| {
        let v = v.trim();
        !v.is_empty() && v != "0" && !v.eq_ignore_ascii_case("false")
    })
}

/// A test that cannot run its check here: in CI that is a failure; elsewhere it says why on
/// standard error (past the harness's capture, so a plain `cargo test` shows it) and the
/// caller returns.
pub fn skip(why: &str) {
    if in_ci() {
        panic!("in CI nothing is skipped, and this test would have: {why}");
    }
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "skipping: {why}");
}

/// What a peer script did: its exit code (`None` when a signal ended it) and what it said.
pub struct Script {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

impl Script {
    /// Whether it exited 0.
    pub fn passed(&self) -> bool {
        self.code == Some(0)
    }

    /// The package whose import ended the script (its last words a `ModuleNotFoundError` or
    /// an `ImportError`), with Python's message; `None` when it ran. A module of
    /// `tests/peer/` itself is no missing package: failing to import it is a failure.
    pub fn missing_package(&self) -> Option<(String, String)> {
        if self.passed() {
            return None;
        }
        let last = self.stderr.lines().rev().find(|l| !l.trim().is_empty())?;
        let last = last.trim();
        if !(last.starts_with("ModuleNotFoundError:") || last.starts_with("ImportError:")) {
            return None;
        }
        // "No module named 'a.b'", "cannot import name 'x' from 'a' (...)".
        let quoted: Vec<&str> = last.split('\'').skip(1).step_by(2).collect();
        let module = if last.contains("No module named") {
            quoted.first()
        } else {
            quoted.get(1).or(quoted.first())
        }
        .map(|m| m.split('.').next().unwrap_or(m).to_string())
        .unwrap_or_else(|| "a package".into());
        if at(&format!("tests/peer/{module}.py")).exists() {
            return None;
        }
        Some((module, last.to_string()))
    }
}

/// `python3 SCRIPT` (a path under the repository root) as a command, arguments to add.
pub fn python3(script: &str) -> Command {
    let mut c = Command::new("python3");
    c.arg(at(script));
    c
}

/// Judges a peer script that ended (or `Err`: `python3` did not start). Returns whether it
/// passed. Only a missing tool is a skip ([`skip`]: a failure in CI): no `python3`, or a
/// package it imports that is not installed. Any other non-zero exit fails the test, with
/// everything the script said on standard output and standard error.
pub fn judge_peer(script: &str, run: std::io::Result<Script>) -> bool {
    let run = match run {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            skip(&format!(
                "the peer check {script} needs python3, which is not installed ({e})"
            ));
            return false;
        }
        Err(e) => panic!("the peer check {script} did not start: {e}"),
    };
    if run.passed() {
        return true;
    }
    if let Some((package, said)) = run.missing_package() {
        skip(&format!(
            "the peer check {script} needs the Python package {package}, which is not \
             installed ({said}); pip install -r tests/peer/requirements.txt"
        ));
        return false;
    }
    let how = match run.code {
        Some(c) => format!("exited {c}"),
        None => "was killed by a signal".into(),
    };
    panic!(
        "the peer check {script} {how}\n--- its standard output:\n{}\n--- its standard error:\n{}",
        run.stdout.trim_end(),
        run.stderr.trim_end()
    );
}

/// Runs a peer-check script `python3 SCRIPT ARGS OUT` and judges it ([`judge_peer`]):
/// `true` when it passed, `false` when a missing tool skips the test (outside CI); a failure
/// of the script fails the test.
pub fn run_peer(script: &str, args: &[&str], out: &Path) -> bool {
    let run = python3(script)
        .args(args)
        .arg(out)
        .output()
        .map(|o| Script {
            code: o.status.code(),
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        });
    judge_peer(script, run)
}

/// The mock-up with a cage of walls around ho1's handover box (front, sides, top and bottom)
/// that reaches back to ho1's body: the only way into the box passes through the body.
pub fn caged_mockup() -> String {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let mut cage = String::new();
    for (name, min, max) in [
        ("cage-front", [0.9, -0.3, 1.0], [1.0, 0.3, 1.6]),
        ("cage-left", [0.9, 0.2, 1.0], [1.8, 0.3, 1.6]),
        ("cage-right", [0.9, -0.3, 1.0], [1.8, -0.2, 1.6]),
        ("cage-top", [0.9, -0.3, 1.5], [1.8, 0.3, 1.6]),
        ("cage-bottom", [0.9, -0.3, 1.0], [1.8, 0.3, 1.1]),
    ] {
        cage.push_str(&format!(
            "[[obstacles]]\nname = \"{name}\"\nmin = {min:?}\nmax = {max:?}\n\n"
        ));
    }
    let front = "approach = [{ min = [0.5, -0.3, 1.0], max = [1.0, 0.3, 1.6] }]\n";
    assert!(text.contains(front));
    text.replacen("[[stations]]", &format!("{cage}[[stations]]"), 1)
        .replacen(front, "", 1)
}

/// A generated yard of `n` operators on a 4 m grid, written in the shorthand (facing east or
/// west by `seed`, approached from the front), two stations at opposite corners, capacity 3.
pub fn yard(n: usize, horizon: usize, seed: u64) -> handover::mission::Mission {
    handover::mission::parse(&yard_text(n, horizon, seed), &format!("yard-{n}.toml")).unwrap()
}

/// The mission file of [`yard`].
pub fn yard_text(n: usize, horizon: usize, seed: u64) -> String {
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let (w, h) = (4.0 * cols as f64 + 4.0, 4.0 * rows as f64 + 4.0);
    let mut text = format!(
        "name = \"yard-{n}\"\n\n[timing]\nhorizon = {}.0\nsample_time = 0.05\nhandover_time = 3.0\n\
         refill_time = 3.0\napproach_window = 2.0\n\n[vehicle]\nstart = [1.0, 1.0, 1.0]\n\
         max_velocity = 1.5\nmax_acceleration = 1.2\ncapacity = 3\n\n[workspace]\n\
         min = [0.0, 0.0, 0.3]\nmax = [{w}, {h}, 5.0]\n\n\
         [[stations]]\nname = \"south\"\nmin = [0.7, 0.2, 0.7]\nmax = [1.3, 0.8, 1.3]\n\n\
         [[stations]]\nname = \"north\"\nmin = [{}, {}, 0.7]\nmax = [{}, {}, 1.3]\n",
        horizon,
        w - 1.3,
        h - 0.8,
        w - 0.7,
        h - 0.2
    );
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    for i in 0..n {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let heading = if (x >> 33).is_multiple_of(2) {
            0.0
        } else {
            std::f64::consts::PI
        };
        text.push_str(&format!(
            "\n[[operators]]\nname = \"w{i}\"\nposition = [{}, {}, 0.0]\nheading = {heading}\n\
             approach = [\"front\"]\n",
            4.0 + 4.0 * (i % cols) as f64,
            4.0 + 4.0 * (i / cols) as f64
        ));
    }
    text
}
