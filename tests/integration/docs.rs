//! The documentation against the code: docs/keys.md is the generated key reference, and every
//! command of docs/tutorial.md runs as written.
//!
//! The tutorial's conventions (its introduction states them for the reader):
//! - a fenced block tagged `sh` is run line by line (`sh -c`, in one empty directory, the
//!   `deltasph` under test first on PATH); each line must exit with status 0, except a line
//!   marked `# refused`, which must be refused (exit status 1);
//! - a block tagged `toml file=NAME` is written to NAME before the blocks after it run;
//! - `<!-- expect: PATH … -->` lists files that must exist once the blocks above it have run;
//! - a `deltasph` command in any other block is an error: every command the page shows is run.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn keys_page() {
    let generated = deltasph::cases::keys_page::keys_markdown().expect("every key has its unit");
    let path = repo().join("docs/keys.md");
    if std::env::var_os("DELTASPH_BLESS").is_some() {
        std::fs::write(&path, &generated).unwrap();
        return;
    }
    let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
    if on_disk != generated {
        let line = on_disk
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .map_or(
                on_disk.lines().count().min(generated.lines().count()),
                |i| i,
            )
            + 1;
        panic!(
            "docs/keys.md differs from the keys in the code (first at line {line}): regenerate it \
             with `DELTASPH_BLESS=1 cargo test --profile test-release --test integration \
             docs::keys_page`"
        );
    }
    // the page holds every case and every key of `deltasph cases --keys`
    for (name, _) in deltasph::cases::registry::builtin_cases()
        .into_iter()
        .chain([("tank", "")])
    {
        assert!(generated.contains(&format!("\n## {name}\n")), "{name}");
        for (k, _, _) in deltasph::cases::registry::describe_keys(name).unwrap() {
            assert!(generated.contains(&format!("| `{k}` |")), "{name}: {k}");
        }
    }
}

/// One step of the tutorial, in page order.
#[derive(Debug)]
enum Step {
    /// Command lines of an `sh` block, with the page line of each.
    Run(Vec<(usize, String)>),
    /// A file to write: its name and text.
    Write(String, String),
    /// Files that must exist now.
    Expect(usize, Vec<String>),
}

/// The steps of a tutorial page, or the first violation of its conventions.
fn steps(page: &str) -> Result<Vec<Step>, String> {
    let mut out = Vec::new();
    let mut lines = page.lines().enumerate().map(|(i, l)| (i + 1, l));
    while let Some((n, line)) = lines.next() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("<!-- expect:") {
            let files = rest.trim_end_matches("-->").split_whitespace();
            out.push(Step::Expect(n, files.map(String::from).collect()));
            continue;
        }
        let Some(info) = t.strip_prefix("```") else {
            continue;
        };
        let mut body = Vec::new();
        for (m, l) in lines.by_ref() {
            if l.trim() == "```" {
                break;
            }
            body.push((m, l.to_string()));
        }
        if info == "sh" {
            let mut cmds: Vec<(usize, String)> = Vec::new();
            let mut pending: Option<(usize, String)> = None;
            for (m, l) in body {
                let (start, mut text) = pending.take().unwrap_or((m, String::new()));
                text.push_str(l.trim());
                if let Some(cont) = text.strip_suffix('\\') {
                    pending = Some((start, format!("{} ", cont.trim_end())));
                } else if !text.is_empty() && !text.starts_with('#') {
                    cmds.push((start, text));
                }
            }
            out.push(Step::Run(cmds));
        } else if let Some(name) = info.strip_prefix("toml file=") {
            let text: Vec<String> = body.into_iter().map(|(_, l)| l).collect();
            out.push(Step::Write(name.trim().to_string(), text.join("\n") + "\n"));
        } else if let Some((m, l)) = body
            .iter()
            .find(|(_, l)| l.trim_start().starts_with("deltasph "))
        {
            return Err(format!(
                "line {m}: `{}` is in a ```{info} block, which the test does not run: put it in \
                 a ```sh block",
                l.trim()
            ));
        }
    }
    Ok(out)
}

/// The programs a tutorial command may start with.
const PROGRAMS: [&str; 6] = ["deltasph", "ls", "head", "grep", "cmp", "cat"];

#[test]
fn tutorial() {
    let page = std::fs::read_to_string(repo().join("docs/tutorial.md")).unwrap();
    let steps = steps(&page).unwrap_or_else(|e| panic!("docs/tutorial.md: {e}"));
    let commands: usize = steps
        .iter()
        .map(|s| if let Step::Run(c) = s { c.len() } else { 0 })
        .sum();
    let expects = steps
        .iter()
        .filter(|s| matches!(s, Step::Expect(..)))
        .count();
    // (the page's blocks were found: a change of the conventions cannot pass by running nothing)
    assert!(
        commands >= 15 && expects >= 4,
        "{commands} commands, {expects} checks"
    );
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_deltasph"));
    let path = format!(
        "{}:{}",
        bin.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let dir = tempfile::tempdir().unwrap();
    let started = Instant::now();
    for step in &steps {
        match step {
            Step::Write(name, text) => std::fs::write(dir.path().join(name), text).unwrap(),
            Step::Expect(n, files) => {
                for f in files {
                    assert!(
                        dir.path().join(f).exists(),
                        "docs/tutorial.md:{n}: {f} does not exist after the commands above it"
                    );
                }
            }
            Step::Run(cmds) => {
                for (n, cmd) in cmds {
                    run_line(dir.path(), &path, *n, cmd);
                }
            }
        }
    }
    eprintln!(
        "docs/tutorial.md: {commands} commands in {:.1} s",
        started.elapsed().as_secs_f64()
    );
}

/// Run one tutorial command in `dir` with `path` as PATH: status 0, or 1 where it is marked
/// `# refused`.
fn run_line(dir: &Path, path: &str, n: usize, cmd: &str) {
    let program = cmd.split_whitespace().next().unwrap_or("");
    assert!(
        PROGRAMS.contains(&program),
        "docs/tutorial.md:{n}: `{program}` is not one of the programs the tutorial may use \
         ({PROGRAMS:?})"
    );
    let refused = cmd.contains("# refused");
    let t = Instant::now();
    let out = Command::new("sh")
        .arg("-c")
        .arg(cmd)
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .unwrap();
    let status = out.status.code();
    let text = format!(
        "docs/tutorial.md:{n}: `{cmd}` exited with {status:?}\nstdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    if refused {
        assert_eq!(status, Some(1), "{text}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("error:"),
            "{text}"
        );
    } else {
        assert_eq!(status, Some(0), "{text}");
    }
    eprintln!("{:6.2} s  {cmd}", t.elapsed().as_secs_f64());
}

#[test]
fn the_conventions_catch_an_unrun_command() {
    let page = "text\n```bash\ndeltasph run x\n```\n";
    assert!(steps(page).unwrap_err().contains("line 3"));
    let page = "```sh\n# a comment\ndeltasph run a \\\n  --set b=1\n```\n<!-- expect: f g -->\n\
                ```toml file=t.toml\nk = 1\n```\n";
    let s = steps(page).unwrap();
    assert!(
        matches!(&s[0], Step::Run(c) if c == &[(3, "deltasph run a --set b=1".to_string())]),
        "{s:?}"
    );
    assert!(matches!(&s[1], Step::Expect(6, f) if f == &["f", "g"]));
    assert!(matches!(&s[2], Step::Write(n, t) if n == "t.toml" && t == "k = 1\n"));
}
