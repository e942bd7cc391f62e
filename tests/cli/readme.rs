//! The README agrees with the program: its command table lists exactly the subcommands of
//! `armcmm --help`, its parameter table exactly the node's declared parameters, its first
//! set-up block runs as written and leaves the repository as it was, and no file of the
//! repository cites a path outside it.

use crate::support::common;

use armcmm::live::config::declared;
use armcmm::ros::args::ParamValue;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn readme() -> String {
    std::fs::read_to_string(common::repo().join("README.md")).expect("read README.md")
}

/// The lines of the `## <title>` section (up to the next `## ` heading).
fn section(text: &str, title: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut inside = false;
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            inside = h.trim() == title;
            continue;
        }
        if inside {
            out.push(line.to_string());
        }
    }
    assert!(!out.is_empty(), "README has no `## {title}` section");
    out
}

/// The rows of the first Markdown table whose header's first cell is `first`: each row's
/// cells, trimmed.
fn table(lines: &[String], first: &str) -> Vec<Vec<String>> {
    let cells = |l: &str| -> Vec<String> {
        l.trim()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect()
    };
    let start = lines
        .iter()
        .position(|l| l.starts_with('|') && cells(l)[0] == first)
        .unwrap_or_else(|| panic!("no table with header `{first}`"));
    lines[start + 2..]
        .iter()
        .take_while(|l| l.starts_with('|'))
        .map(|l| cells(l))
        .collect()
}

fn code(cell: &str) -> String {
    cell.trim().trim_matches('`').to_string()
}

/// The fenced blocks of a section with the given info string.
fn fenced(lines: &[String], info: &str) -> Vec<Vec<String>> {
    let mut blocks = Vec::new();
    let mut cur: Option<Vec<String>> = None;
    let mut other = false;
    for l in lines {
        let t = l.trim_start();
        if let Some(rest) = t.strip_prefix("```") {
            match (&mut cur, other) {
                (Some(_), _) => blocks.push(cur.take().expect("block")),
                (None, true) => other = false,
                (None, false) if rest.trim() == info => cur = Some(Vec::new()),
                (None, false) => other = true,
            }
            continue;
        }
        if let Some(b) = &mut cur {
            b.push(l.clone());
        }
    }
    assert!(cur.is_none(), "unclosed fence");
    blocks
}

#[test]
fn readme_command_table_lists_exactly_the_subcommands_of_help() {
    let o = common::armcmm().arg("--help").output().expect("run armcmm");
    assert!(o.status.success());
    let help = String::from_utf8(o.stdout).expect("utf-8 help");
    let mut in_cmds = false;
    let mut from_help = Vec::new();
    for line in help.lines() {
        if line.starts_with("Commands:") {
            in_cmds = true;
            continue;
        }
        if in_cmds {
            if line.trim().is_empty() {
                break;
            }
            let name = line.split_whitespace().next().expect("name");
            if name != "help" {
                from_help.push(name.to_string());
            }
        }
    }
    assert!(
        from_help.len() >= 10,
        "too few subcommands in --help: {from_help:?}"
    );
    let text = readme();
    let rows = table(&section(&text, "Command line"), "subcommand");
    let from_readme: Vec<String> = rows.iter().map(|r| code(&r[0])).collect();
    assert_eq!(
        from_readme, from_help,
        "README's command table against `armcmm --help`"
    );
}

fn shown(v: &ParamValue) -> Vec<String> {
    match v {
        ParamValue::Bool(b) => vec![b.to_string()],
        ParamValue::Integer(i) => vec![i.to_string()],
        ParamValue::Double(d) => vec![format!("{d:?}")],
        ParamValue::String(s) if s.is_empty() => vec!["\"\"".into()],
        ParamValue::String(s) => vec![s.clone()],
        ParamValue::StringArray(a) => a.clone(),
        other => panic!("no README form for {other:?}"),
    }
}

#[test]
fn readme_parameter_table_lists_exactly_the_declared_parameters() {
    let text = readme();
    let rows = table(&section(&text, "ROS 2 interface"), "parameter");
    let readme: Vec<(String, String)> = rows.iter().map(|r| (code(&r[0]), r[1].clone())).collect();
    let names: Vec<&str> = readme.iter().map(|(n, _)| n.as_str()).collect();
    let decl = declared();
    let declared_names: Vec<&str> = decl.iter().map(|(n, _)| *n).collect();
    assert_eq!(
        names, declared_names,
        "README's parameter table against the node's"
    );
    let defaults: BTreeMap<&str, &str> = readme
        .iter()
        .map(|(n, d)| (n.as_str(), d.as_str()))
        .collect();
    for (name, value) in &decl {
        let cell = defaults[name];
        if *name == "calibration_file" {
            assert!(cell.contains("required"), "{name}: {cell}");
            continue;
        }
        for v in shown(value) {
            assert!(
                cell.contains(&v),
                "README's default of {name} is `{cell}`; declared {v}"
            );
        }
    }
}

/// The shell commands of a block: continuation lines joined, comments dropped, split into
/// words (the README's blocks use no quoting).
fn commands(block: &[String]) -> Vec<Vec<String>> {
    let mut joined = String::new();
    let mut out = Vec::new();
    for l in block {
        let l = l.split(" #").next().expect("line");
        if let Some(head) = l.trim_end().strip_suffix('\\') {
            joined.push_str(head);
            joined.push(' ');
            continue;
        }
        joined.push_str(l);
        let words: Vec<String> = joined.split_whitespace().map(str::to_string).collect();
        if !words.is_empty() {
            out.push(words);
        }
        joined.clear();
    }
    out
}

/// Every file under the repository (not the build output, git or the Python venv), with
/// its contents.
fn tree(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let skip = [
        "target",
        ".git",
        ".ci/venv",
        "fuzz/target",
        "fuzz/artifacts",
        "fuzz/corpus",
    ];
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).expect("read dir") {
            let p = e.expect("entry").path();
            let rel = p.strip_prefix(root).expect("inside").to_path_buf();
            if skip.iter().any(|s| rel == Path::new(s)) || rel.ends_with("__pycache__") {
                continue;
            }
            let ft = std::fs::symlink_metadata(&p).expect("metadata").file_type();
            if ft.is_dir() {
                stack.push(p);
            } else if ft.is_file() {
                out.insert(rel, std::fs::read(&p).expect("read file"));
            }
        }
    }
    out
}

#[test]
fn readme_first_setup_block_runs_as_written_and_leaves_the_repository_unchanged() {
    let text = readme();
    let setup = section(&text, "Set-up");
    let blocks = fenced(&setup, "sh");
    assert_eq!(
        blocks.len(),
        2,
        "the set-up section holds exactly two sh blocks"
    );
    assert!(
        blocks[1].iter().any(|l| l.contains(".ci/run")),
        "the second block runs every test: {:?}",
        blocks[1]
    );
    let cmds = commands(&blocks[0]);
    let scratch = "/tmp/armcmm-tour";
    let dir = common::temp_dir("readme-tour");
    let dir_s = dir.to_str().expect("utf-8 temp dir").to_string();
    let place = |w: &str| w.replace(scratch, &dir_s);
    let repo = common::repo();
    let before = tree(&repo);
    let mut ran = 0;
    for words in &cmds {
        match words[0].as_str() {
            "mkdir" => {
                assert_eq!(words[1], "-p");
                assert_eq!(
                    words[2], scratch,
                    "the block works in its scratch directory"
                );
                std::fs::create_dir_all(place(&words[2])).expect("mkdir");
            }
            "cargo" => {
                let sep = words
                    .iter()
                    .position(|w| w == "--")
                    .expect("cargo run -- ...");
                assert_eq!(&words[1..sep], ["run", "--release", "--locked"]);
                let args: Vec<String> = words[sep + 1..].iter().map(|w| place(w)).collect();
                let o = common::armcmm()
                    .args(&args)
                    .current_dir(&repo)
                    .env("RUST_LOG", "warn")
                    .output()
                    .expect("run armcmm");
                assert!(
                    o.status.success(),
                    "`armcmm {}` failed: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&o.stderr)
                );
                ran += 1;
            }
            other => panic!("unexpected command `{other}` in the README's first block"),
        }
    }
    assert_eq!(ran, 2, "calibrate and evaluate");
    assert!(dir.join("calibrated.yaml").is_file());
    let after = tree(&repo);
    let changed: Vec<_> = after
        .iter()
        .filter(|(p, c)| before.get(*p) != Some(*c))
        .map(|(p, _)| p.clone())
        .chain(before.keys().filter(|p| !after.contains_key(*p)).cloned())
        .collect();
    assert!(
        changed.is_empty(),
        "the block changed the repository: {changed:?}"
    );
}

#[test]
fn no_file_in_the_repository_cites_a_path_outside_it() {
    let repo = common::repo();
    // Spelled in pieces so this file does not match itself.
    let outside = [
        ["..", "/shared"].concat(),
        ["/work", "/"].concat(),
        ["MODEL", ".md"].concat(),
        ["INTEROP", ".md"].concat(),
        ["METROLOGY", ".md"].concat(),
        ["STYLE", ".md"].concat(),
    ];
    let mut found = Vec::new();
    for (rel, bytes) in tree(&repo) {
        let Ok(text) = std::str::from_utf8(&bytes) else {
            continue;
        };
        for (n, line) in text.lines().enumerate() {
            for o in &outside {
                if line.contains(o.as_str()) {
                    found.push(format!("{}:{}: {o}", rel.display(), n + 1));
                }
            }
        }
        // Relative Markdown links must land on a file of the repository.
        if rel.extension().is_some_and(|e| e == "md") {
            let base = repo.join(&rel).parent().expect("parent").to_path_buf();
            for (n, line) in text.lines().enumerate() {
                for part in line.split("](").skip(1) {
                    let target = part.split(')').next().expect("target");
                    let target = target.split('#').next().expect("path");
                    if target.is_empty() || target.contains("://") || target.starts_with('/') {
                        continue;
                    }
                    let resolved = base.join(target);
                    let inside = resolved
                        .canonicalize()
                        .map(|p| p.starts_with(repo.canonicalize().expect("repo")))
                        .unwrap_or(false);
                    if !inside {
                        found.push(format!("{}:{}: link {target}", rel.display(), n + 1));
                    }
                }
            }
        }
    }
    assert!(found.is_empty(), "paths outside the repository: {found:#?}");
}
