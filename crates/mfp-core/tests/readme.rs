//! The README's Rust code is the code of `examples/` (between the `// README: begin` and
//! `// README: end` markers, one indent level out), and those examples run here.

#[path = "../examples/online.rs"]
mod online;
#[path = "../examples/planning.rs"]
mod planning;
#[path = "../examples/quick_start.rs"]
mod quick_start;

const README: &str = include_str!("../../../README.md");

/// The README's ```rust blocks, in order.
fn readme_blocks() -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in README.lines() {
        match &mut current {
            None if line.trim_end() == "```rust" => current = Some(String::new()),
            Some(block) if line.trim_end() == "```" => {
                blocks.push(std::mem::take(block));
                current = None;
            }
            Some(block) => {
                block.push_str(line);
                block.push('\n');
            }
            None => {}
        }
    }
    blocks
}

/// The marked part of an example, one indent level out.
fn marked(source: &str) -> String {
    let mut out = String::new();
    let mut inside = false;
    for line in source.lines() {
        match line.trim() {
            "// README: begin" => inside = true,
            "// README: end" => inside = false,
            _ if inside => {
                out.push_str(line.strip_prefix("    ").unwrap_or(line));
                out.push('\n');
            }
            _ => {}
        }
    }
    out
}

#[test]
fn readme_shows_the_examples_verbatim() {
    let blocks = readme_blocks();
    let examples = [
        ("examples/online.rs", include_str!("../examples/online.rs")),
        (
            "examples/planning.rs",
            include_str!("../examples/planning.rs"),
        ),
        (
            "examples/quick_start.rs",
            include_str!("../examples/quick_start.rs"),
        ),
    ];
    assert_eq!(
        blocks.len(),
        examples.len(),
        "README ```rust blocks vs examples"
    );
    for (block, (file, source)) in blocks.iter().zip(examples) {
        let code = marked(source);
        assert!(!code.is_empty(), "{file}: no README markers");
        assert_eq!(block, &code, "README block differs from {file}");
        assert!(
            !block.lines().any(|l| l.starts_with("# ") || l == "#"),
            "README block of {file} has a hidden doctest line"
        );
    }
}

#[test]
fn the_examples_run() {
    online::main().unwrap();
    planning::main().unwrap();
    quick_start::main().unwrap();
}
