//! Shared helpers: run the binary, temporary directories, fixtures.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root (the root package's manifest directory).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A path under the repository root.
pub fn repo(rel: &str) -> PathBuf {
    root().join(rel)
}

/// What one run of the binary produced.
#[derive(Debug)]
pub struct Output {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Output {
    /// The stdout as JSON.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.stdout).unwrap_or_else(|e| {
            panic!(
                "stdout is not JSON ({e}):\n{}\nstderr:\n{}",
                self.stdout, self.stderr
            )
        })
    }

    /// Asserts the exit code and that stderr contains every fragment.
    #[track_caller]
    pub fn assert_fails(&self, code: i32, fragments: &[&str]) {
        assert_eq!(
            self.code, code,
            "exit code; stderr:\n{}\nstdout:\n{}",
            self.stderr, self.stdout
        );
        for f in fragments {
            assert!(
                self.stderr.contains(f),
                "stderr lacks {f:?}:\n{}",
                self.stderr
            );
        }
    }

    /// Asserts success.
    #[track_caller]
    pub fn assert_ok(&self) {
        assert_eq!(
            self.code, 0,
            "stderr:\n{}\nstdout:\n{}",
            self.stderr, self.stdout
        );
    }
}

/// Runs `solidtex ARGS` in the repository root.
pub fn solidtex<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_solidtex"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run solidtex");
    Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A fresh temporary directory.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("tempdir")
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write test file");
    p
}

/// Files with extension `ext` directly in `dir` (repository-relative), sorted.
pub fn files(dir: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo(dir))
        .unwrap_or_else(|e| panic!("read {dir}: {e}"))
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    v
}

/// Asserts that `dir` holds no file other than those named (no output, no temporary left over).
#[track_caller]
pub fn assert_only(dir: &Path, names: &[&str]) {
    let mut found: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    found.sort();
    let mut want: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(found, want, "files in {}", dir.display());
}

/// The study's 20 mm cube (1 452 triangles), shipped as a fixture.
pub const CUBE: &str = "fixtures/cube20_grid.stl";

/// Reads an STL written by the binary, with the library (not the binary's own report).
pub fn read_mesh(p: &Path) -> solidtex_mesh::Mesh {
    solidtex_stl::read_stl(p).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs `pipeline_json` (written to a temporary file) on `input`; returns the output, the dir
/// (keep it alive), and the output and report paths.
pub fn run_inline(
    pipeline_json: &str,
    input: &str,
    extra: &[&str],
) -> (Output, tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempdir();
    let pipeline = write(dir.path(), "p.json", pipeline_json);
    let out = dir.path().join("out.stl");
    let report = dir.path().join("report.json");
    let mut args: Vec<String> = vec![
        "run".into(),
        pipeline.display().to_string(),
        input.into(),
        "-o".into(),
        out.display().to_string(),
        "--report".into(),
        report.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    (solidtex(&args), dir, out, report)
}

/// Runs `solidtex ARGS` in the repository root with `input` on its standard input.
pub fn solidtex_with_stdin<S: AsRef<std::ffi::OsStr>>(args: &[S], input: &[u8]) -> Output {
    use std::io::Write;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_solidtex"))
        .args(args)
        .current_dir(root())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run solidtex");
    let mut stdin = child.stdin.take().expect("stdin");
    let input = input.to_vec();
    // From a thread: the child may exit (or fill its output pipes) before reading it all.
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(&input);
    });
    let out = child.wait_with_output().expect("wait for solidtex");
    writer.join().expect("stdin writer");
    Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}
