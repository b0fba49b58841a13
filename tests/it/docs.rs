//! The documentation as files: the README stays a front door, the manual in
//! docs/ carries no history, and every relative link in them leads to a file
//! and a heading that exist.

use crate::common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The longest the README may be, in lines: the front door, not the manual.
const README_MAX_LINES: usize = 250;

/// README.md, ARCHITECTURE.md and every docs/*.md.
fn pages() -> Vec<PathBuf> {
    let mut pages = vec![common::repo("README.md"), common::repo("ARCHITECTURE.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(common::repo("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    assert!(docs.len() > 5, "docs/*.md: {docs:?}");
    pages.extend(docs);
    pages
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The text outside fenced code blocks, line by line (a `#` in a shell
/// block is no heading, a `](` in one no link).
fn prose(text: &str) -> Vec<&str> {
    let mut fenced = false;
    text.lines()
        .filter(|l| {
            if l.trim_start().starts_with("```") {
                fenced = !fenced;
                return false;
            }
            !fenced
        })
        .collect()
}

/// A heading's anchor as GitHub makes it: lowercase, spaces to `-`, every
/// other character but letters, digits, `-` and `_` dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of a page's headings, a repeated one numbered as GitHub
/// numbers it (`x`, `x-1`, `x-2`).
fn anchors(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in prose(text) {
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if !(1..=6).contains(&hashes) || !line[hashes..].starts_with(' ') {
            continue;
        }
        let base = slug(&line[hashes..]);
        let mut s = base.clone();
        let mut n = 0;
        while out.contains(&s) {
            n += 1;
            s = format!("{base}-{n}");
        }
        out.insert(s);
    }
    out
}

/// The targets of a page's markdown links and images, `](target)`, outside
/// code blocks and inline code spans (which may run over a line break).
fn links(text: &str) -> Vec<String> {
    let prose = prose(text).join("\n");
    let outside_code: String = prose.split('`').step_by(2).collect();
    let mut out = vec![];
    let mut rest = outside_code.as_str();
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        let end = rest
            .find(')')
            .unwrap_or_else(|| panic!("a link without its `)`: {rest}"));
        out.push(rest[..end].trim().to_string());
        rest = &rest[end..];
    }
    out
}

#[test]
fn the_readme_is_a_front_door() {
    let readme = read(&common::repo("README.md"));
    let n = readme.lines().count();
    assert!(
        n <= README_MAX_LINES,
        "README.md has {n} lines, more than {README_MAX_LINES}: the rest belongs in docs/"
    );
}

#[test]
fn the_readme_and_docs_name_no_issue() {
    let mut found = vec![];
    for page in pages()
        .into_iter()
        .filter(|p| !p.ends_with("ARCHITECTURE.md"))
    {
        let text = read(&page).to_lowercase();
        for (i, _) in text.match_indices("issue") {
            let after = text[i + "issue".len()..].trim_start_matches('s');
            let gap = after.len() - after.trim_start().len();
            let after = after.trim_start().trim_start_matches('#');
            if gap > 0 && after.starts_with(|c: char| c.is_ascii_digit()) {
                let line = text[..i].matches('\n').count() + 1;
                found.push(format!("{}:{line}", page.display()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "history belongs in CHANGELOG.md, not \"issue N\": {found:?}"
    );
}

#[test]
fn every_relative_link_leads_to_a_file_and_a_heading() {
    let mut broken = vec![];
    let mut checked = 0;
    for page in pages() {
        let text = read(&page);
        let dir = page.parent().unwrap();
        for target in links(&text) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            checked += 1;
            let (path, anchor) = match target.split_once('#') {
                Some((p, a)) => (p, Some(a)),
                None => (target.as_str(), None),
            };
            let file = if path.is_empty() {
                page.clone()
            } else {
                dir.join(path)
            };
            if !file.exists() {
                broken.push(format!("{}: {target}: no such file", page.display()));
                continue;
            }
            if let Some(anchor) = anchor {
                if file.extension().is_none_or(|e| e != "md") {
                    broken.push(format!(
                        "{}: {target}: an anchor into no page",
                        page.display()
                    ));
                } else if !anchors(&read(&file)).contains(anchor) {
                    broken.push(format!(
                        "{}: {target}: no heading with that anchor",
                        page.display()
                    ));
                }
            }
        }
    }
    assert!(checked > 50, "only {checked} relative links found");
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn slugs_are_githubs() {
    assert_eq!(slug(" Outputs (`--out DIR`)"), "outputs---out-dir");
    assert_eq!(slug(" The operator's stop"), "the-operators-stop");
    assert_eq!(slug(" `summary.json`"), "summaryjson");
    assert_eq!(
        slug(" The host, each control period h (`[rig]` in the scenario)"),
        "the-host-each-control-period-h-rig-in-the-scenario"
    );
    assert_eq!(
        anchors("# A\n## A\n```\n# not a heading\n```\n### A\n"),
        ["a", "a-1", "a-2"].map(String::from).into()
    );
    assert_eq!(
        links("[x](a.md#b) `[y](no)` ![z](images/c.jpg)\n```\n[w](no)\n```\n"),
        ["a.md#b", "images/c.jpg"]
    );
}

/// The fenced code blocks of `text`, each as its lines.
fn code_blocks(text: &str) -> Vec<Vec<&str>> {
    let (mut blocks, mut open): (Vec<Vec<&str>>, Option<Vec<&str>>) = (Vec::new(), None);
    for l in text.lines() {
        if l.trim_start().starts_with("```") {
            match open.take() {
                Some(b) => blocks.push(b),
                None => open = Some(Vec::new()),
            }
        } else if let Some(b) = open.as_mut() {
            b.push(l);
        }
    }
    blocks
}

/// The README's main command (`cargo run -- run`: the default scenario,
/// which `testbed run --urdf urdf/exo.urdf --load III` is too) prints the
/// very table the README shows; checked on the suite's one run of it
/// (`rapier::the_main_command_runs_the_full_testbed_on_rapier`).
pub fn the_readme_table_is_what_the_main_command_prints(stdout: &str) {
    let readme = read(&common::repo("README.md"));
    let table = code_blocks(&readme)
        .into_iter()
        .find(|b| b.first().is_some_and(|l| l.starts_with("controller ")))
        .expect("the README shows the main command's table");
    let printed: Vec<&str> = stdout
        .lines()
        .skip_while(|l| !l.starts_with("controller "))
        .take(table.len())
        .collect();
    assert_eq!(printed, table, "README's table vs `testbed run`:\n{stdout}");
}

/// docs/outputs.md's "What `testbed run` prints" is, line for line, what
/// the main command prints (the header included: the model line, the
/// subject, the moves, the reference's recorded span and re-timing).
pub fn the_outputs_page_shows_what_the_main_command_prints(stdout: &str) {
    let page = read(&common::repo("docs/outputs.md"));
    let block = code_blocks(&page)
        .into_iter()
        .find(|b| {
            b.first()
                .is_some_and(|l| l.starts_with("scenario default "))
        })
        .expect("outputs.md shows the main command's output");
    // The suite's run names the URDF by its path (`--urdf urdf/exo.urdf`),
    // the page's by the embedded copy: the model line is compared after
    // its source.
    let after_source = |l: &str| match l.strip_prefix("model ") {
        Some(rest) => rest
            .split_once(": ")
            .map_or(l.to_string(), |(_, r)| r.to_string()),
        None => l.to_string(),
    };
    // Up to the table's last row (what follows it depends on --out).
    let table = block
        .iter()
        .position(|l| l.starts_with("controller "))
        .unwrap();
    let end = block[table..]
        .iter()
        .position(|l| l.is_empty())
        .map_or(block.len(), |e| table + e);
    let printed: Vec<String> = stdout.lines().take(end).map(after_source).collect();
    let shown: Vec<String> = block[..end].iter().map(|l| after_source(l)).collect();
    assert_eq!(printed, shown, "outputs.md vs `testbed run`:\n{stdout}");
}

/// The README's three commands that reproduce the paper paste into bash
/// (written out, no brace expansion) and run, and its table of their
/// figures is what they print.
#[test]
fn the_readme_paper_commands_run_and_print_its_figures() {
    let readme = read(&common::repo("README.md"));
    let commands: Vec<&str> = code_blocks(&readme)
        .into_iter()
        .flatten()
        .filter(|l| l.contains("--scenario scenarios/paper-sim-load-"))
        .collect();
    assert_eq!(commands.len(), 3, "{commands:?}");
    // The table: | load | TSC-LADRC RMSE | TSC RMSE | TSC-LADRC settled | TSC settled |
    let rows: Vec<Vec<String>> = readme
        .lines()
        .filter(|l| l.starts_with("| I") && l.matches('|').count() == 6)
        .map(|l| l.split('|').map(|c| c.trim().to_string()).collect())
        .collect();
    assert_eq!(rows.len(), 3, "the README's paper table");
    for (cmd, row) in commands.iter().zip(&rows) {
        assert!(!cmd.contains('{'), "{cmd}: no brace expansion");
        let args: Vec<&str> = cmd
            .strip_prefix("cargo run -- ")
            .unwrap_or_else(|| panic!("{cmd}: pastes as `cargo run -- ...`"))
            .split_whitespace()
            .collect();
        assert!(
            args[2].ends_with(&format!("-{}.toml", row[1])),
            "{cmd} vs row {row:?}"
        );
        let out = common::tmp(&format!("readme-paper-{}", row[1]));
        let mut with_out = args.clone();
        with_out.extend(["--out", out.to_str().unwrap()]);
        let stdout = common::ok(&common::testbed(&with_out));
        // Columns: controller, RMSE hip, RMSE knee, ...: the RMSE as
        // printed; the settled max |e| to 4 places from summary.json's full
        // figure (rounding the printed 5 places again gave 0.0092 for
        // 0.009148).
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let figures = |name: &str| -> [String; 2] {
            let c: Vec<&str> = stdout
                .lines()
                .find(|l| l.starts_with(&format!("{name} ")))
                .unwrap_or_else(|| panic!("{cmd}: no {name} row:\n{stdout}"))
                .split_whitespace()
                .collect();
            let run = json["runs"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["controller"] == name)
                .unwrap();
            let settled = |j: &str| {
                format!(
                    "{:.4}",
                    run["joints"][j]["max_abs_error_settled"].as_f64().unwrap()
                )
            };
            [
                format!("{} / {}", c[1], c[2]),
                format!("{} / {}", settled("hip"), settled("knee")),
            ]
        };
        let (l, t) = (figures("tsc-ladrc"), figures("tsc"));
        assert_eq!(
            [&row[2], &row[3], &row[4], &row[5]],
            [&l[0], &t[0], &l[1], &t[1]],
            "{cmd}: README row vs printed:\n{stdout}"
        );
    }
}

/// The lists the docs keep by hand, checked against what they list:
/// scenarios.md's `controllers` row names every registered controller
/// and nothing else; its "Shipped scenarios" names every scenario file of
/// `scenarios/` and nothing else, and says which controllers default.toml
/// runs.
#[test]
fn the_docs_lists_match_the_registry_and_scenarios() {
    let page = read(&common::repo("docs/scenarios.md"));
    let row = page
        .lines()
        .find(|l| l.starts_with("| `controllers` |"))
        .expect("scenarios.md has the controllers row");
    let allowed = row.split('|').nth(4).unwrap();
    let mut listed: Vec<&str> = allowed
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|s| s.trim_matches('"'))
        .collect();
    listed.sort();
    let mut registered: Vec<String> = exo_testbed::control::Registry::current()
        .names()
        .iter()
        .map(|n| n.name().to_string())
        .collect();
    registered.sort();
    assert_eq!(
        listed, registered,
        "scenarios.md's controllers row vs the registry"
    );
    let shipped = &page[page.find("## Shipped scenarios").unwrap()..];
    let shipped = &shipped[..shipped[3..].find("\n## ").map_or(shipped.len(), |e| e + 3)];
    let mut named: Vec<&str> = shipped
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|s| s.ends_with(".toml"))
        .collect();
    named.sort();
    named.dedup();
    let mut files: Vec<String> = std::fs::read_dir(common::repo("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f.ends_with(".toml"))
        .collect();
    files.sort();
    assert_eq!(named, files, "scenarios.md's shipped list vs scenarios/");
    let default = exo_testbed::scenario::Scenario::embedded_default().unwrap();
    let said = shipped
        .split("`default.toml` (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .unwrap();
    for c in &default.controllers {
        let label = match c.name() {
            "tsc-ladrc" => "TSC-LADRC",
            "tsc" => "TSC",
            "pid" => "PID",
            other => other,
        };
        assert!(said.contains(label), "default.toml runs {c}: {said}");
    }
}

/// Every page of the manual (docs/*.md) is in the README's list of it
/// (issue 43: patients.md was missing from it).
#[test]
fn the_readme_lists_every_page_of_the_manual() {
    let readme = read(&common::repo("README.md"));
    let list = readme
        .split("- The manual, one page per subject:")
        .nth(1)
        .and_then(|rest| rest.split("\n\n").next())
        .expect("the README's list of the manual");
    let missing: Vec<String> = pages()
        .iter()
        .filter(|p| p.parent().is_some_and(|d| d.ends_with("docs")))
        .map(|p| format!("(docs/{})", p.file_name().unwrap().to_string_lossy()))
        .filter(|link| !list.contains(link.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "not in the README's manual list: {missing:?}"
    );
}
