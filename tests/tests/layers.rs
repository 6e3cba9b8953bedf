//! The tree's layers: within each crate, no two top-level modules import each other, directly or
//! around a circle, and no source file outside the tests (test folders, a module's `tests.rs`)
//! is over 600 lines. Read from the sources: each `crate::module` a file names (a
//! `use crate::{a, b::c}` names `a` and `b`; a name the crate root re-exports counts as the
//! module it comes from). A folder whose `mod.rs` only declares modules (`shared/src/paper/`)
//! groups them: each of its modules counts as top-level, and `crate::paper::kinematics` names
//! `kinematics`.

use quadvtc_tests::repo_root;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The crates' source folders, with their root file.
const CRATES: &[(&str, &str)] = &[
    ("shared/src", "lib.rs"),
    ("services/ipc/src", "lib.rs"),
    ("services/physics/src", "lib.rs"),
    ("services/bridge/src", "lib.rs"),
    ("services/viewer/src", "main.rs"),
    ("launch/src", "main.rs"),
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The first path segments after each `crate::` in `text` (inside `crate::{...}`, each item's).
fn crate_references(text: &str) -> Vec<String> {
    let mut names = Vec::new();
    for (at, _) in text.match_indices("crate::") {
        if text[..at].ends_with(|c: char| is_ident(c) || c == '$') {
            continue; // `quadvtc_shared::…` is another crate; `$crate` a macro's
        }
        let rest = &text[at + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut item = String::new();
            let mut first_of_item = true;
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        first_of_item = true;
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 && first_of_item {
                    if is_ident(c) {
                        item.push(c);
                    } else if !item.is_empty() {
                        names.push(std::mem::take(&mut item));
                        first_of_item = false;
                    }
                }
            }
            if !item.is_empty() {
                names.push(item);
            }
        } else {
            names.push(rest.chars().take_while(|&c| is_ident(c)).collect());
        }
    }
    names
}

/// `text` without its comments (a doc link to a module is not an import of it).
fn code_of(text: &str) -> String {
    text.lines().map(|l| l.split("//").next().unwrap_or_default()).collect::<Vec<_>>().join("\n")
}

/// What the crate root re-exports: name -> the module it comes from (`pub use module::{a, b}`).
fn root_reexports(root: &str, modules: &BTreeSet<String>) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    for statement in root.split(';') {
        let Some(at) = statement.find("pub use ") else { continue };
        let path = statement[at + "pub use ".len()..].trim().trim_start_matches("crate::").trim_start_matches("self::");
        let Some((module, items)) = path.split_once("::") else { continue };
        if !modules.contains(module) {
            continue;
        }
        for item in items.trim_matches(|c| c == '{' || c == '}').split(',') {
            let name = item.rsplit("::").next().unwrap_or("").split(" as ").last().unwrap_or("").trim();
            if !name.is_empty() {
                map.insert(name.to_string(), module.to_string());
            }
        }
    }
    map
}

/// A module's unit tests, kept in a file of their own (`module/tests.rs`).
fn is_unit_tests(file: &Path) -> bool {
    file.file_name().is_some_and(|n| n == "tests.rs")
}

/// The folders of `src` that only group modules: a `mod.rs` of nothing but `pub mod x;` lines
/// (and comments).
fn grouping_folders(src: &Path) -> BTreeSet<String> {
    let mut folders = BTreeSet::new();
    for entry in std::fs::read_dir(src).unwrap().flatten() {
        let Ok(text) = std::fs::read_to_string(entry.path().join("mod.rs")) else { continue };
        let code = code_of(&text);
        let mut statements = code.split(';').map(str::trim).filter(|s| !s.is_empty()).peekable();
        if statements.peek().is_some() && statements.all(|s| s.starts_with("pub mod ") && !s.contains('{')) {
            folders.insert(entry.file_name().to_string_lossy().into_owned());
        }
    }
    folders
}

/// `text` with the grouping folders taken out of its paths (`crate::paper::kinematics` ->
/// `crate::kinematics`).
fn without_groupings(text: &str, groupings: &BTreeSet<String>) -> String {
    let mut text = text.to_string();
    for g in groupings {
        text = text.replace(&format!("crate::{g}::"), "crate::");
    }
    text
}

/// Which top-level module a file belongs to (`a.rs`, `a/mod.rs`, `a/b.rs` -> `a`; the root -> None);
/// under a grouping folder `g`, `g/a.rs` and `g/a/b.rs` -> `a`, and `g/mod.rs` -> None.
fn module_of(src: &Path, file: &Path, root_file: &str, groupings: &BTreeSet<String>) -> Option<String> {
    let relative = file.strip_prefix(src).unwrap();
    let mut parts = relative.components().map(|c| c.as_os_str().to_str().unwrap_or_default().to_string());
    let mut first = parts.next()?;
    if first == root_file {
        return None;
    }
    if groupings.contains(&first) {
        first = parts.next()?;
        if first == "mod.rs" {
            return None;
        }
    }
    Some(first.trim_end_matches(".rs").to_string())
}

/// The module graph of one crate: module -> the modules it imports.
fn graph(src: &Path, root_file: &str) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let groupings = grouping_folders(src);
    let modules: BTreeSet<String> = files.iter().filter_map(|f| module_of(src, f, root_file, &groupings)).collect();
    let root = without_groupings(&std::fs::read_to_string(src.join(root_file)).unwrap(), &groupings);
    let root = groupings.iter().fold(root, |text, g| text.replace(&format!("pub use {g}::"), "pub use "));
    let reexports = root_reexports(&root, &modules);
    let mut edges: BTreeMap<String, BTreeSet<String>> = modules.iter().map(|m| (m.clone(), BTreeSet::new())).collect();
    // A module's unit tests in its own `tests.rs` may use anything.
    for file in files.iter().filter(|f| !is_unit_tests(f)) {
        let Some(from) = module_of(src, file, root_file, &groupings) else { continue };
        let text = without_groupings(&std::fs::read_to_string(file).unwrap(), &groupings);
        // The module's own tests may use anything.
        let text = text.split("#[cfg(test)]").next().unwrap_or_default();
        for name in crate_references(&code_of(text)) {
            let to = if modules.contains(&name) { Some(name) } else { reexports.get(&name).cloned() };
            if let Some(to) = to.filter(|t| *t != from) {
                edges.get_mut(&from).unwrap().insert(to);
            }
        }
    }
    edges
}

/// A circle through `start`, if there is one (depth-first).
fn circle_through(edges: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn visit(
        edges: &BTreeMap<String, BTreeSet<String>>,
        start: &str,
        at: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        for next in &edges[at] {
            if next == start {
                path.push(next.clone());
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if visit(edges, start, next, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_string()];
    visit(edges, start, start, &mut path, &mut BTreeSet::new()).then_some(path)
}

#[test]
fn the_references_of_a_file_are_read_as_rust_names_them() {
    let text = "use crate::{isolation::iceoryx_config, stop_signals::stop_requested, Ipc};\nlet x = crate::nodes::ControllerKind::VTC; quadvtc_shared::config::X; $crate::y";
    assert_eq!(crate_references(text), ["isolation", "stop_signals", "Ipc", "nodes"]);
    let modules: BTreeSet<String> = ["peers".to_string(), "isolation".to_string()].into();
    let map = root_reexports(
        "pub mod peers;\npub use peers::{alive_node_names, dead_peers};\npub use isolation::open_node;",
        &modules,
    );
    assert_eq!(map.get("dead_peers").map(String::as_str), Some("peers"));
    assert_eq!(map.get("open_node").map(String::as_str), Some("isolation"));
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    edges.insert("a".into(), ["b".to_string()].into());
    edges.insert("b".into(), ["c".to_string()].into());
    edges.insert("c".into(), ["a".to_string()].into());
    assert_eq!(circle_through(&edges, "a"), Some(vec!["a".to_string(), "b".into(), "c".into(), "a".into()]));
    edges.get_mut("c").unwrap().clear();
    assert_eq!(circle_through(&edges, "a"), None);
}

#[test]
fn no_two_modules_of_a_crate_import_each_other_around_a_circle() {
    let mut circles = Vec::new();
    for (src, root_file) in CRATES {
        let edges = graph(&repo_root().join(src), root_file);
        assert!(edges.len() >= 3, "{src}: only {} modules found", edges.len());
        if *src == "shared/src" {
            // The grouping folders are seen through: their modules are what is checked.
            for module in ["kinematics", "planner", "messages", "graph", "laws"] {
                assert!(edges.contains_key(module), "{src}: module {module} not found among {:?}", edges.keys());
            }
            assert!(edges["planner"].contains("kinematics"), "{:?}", edges["planner"]);
        }
        for module in edges.keys() {
            if let Some(circle) = circle_through(&edges, module) {
                circles.push(format!("{src}: {}", circle.join(" -> ")));
            }
        }
    }
    assert!(circles.is_empty(), "import circles:\n{}", circles.join("\n"));
}

#[test]
fn no_source_file_outside_the_tests_is_over_600_lines() {
    let mut long = Vec::new();
    let mut files = Vec::new();
    for dir in ["shared", "services", "launch"] {
        rust_files(&repo_root().join(dir), &mut files);
    }
    let test_or_build =
        |f: &Path| is_unit_tests(f) || f.components().any(|c| c.as_os_str() == "tests" || c.as_os_str() == "target");
    for file in files.iter().filter(|f| !test_or_build(f)) {
        let lines = std::fs::read_to_string(file).unwrap().lines().count();
        if lines > 600 {
            long.push(format!("{}: {lines} lines", file.strip_prefix(repo_root()).unwrap().display()));
        }
    }
    assert!(long.is_empty(), "over 600 lines:\n{}", long.join("\n"));
}
