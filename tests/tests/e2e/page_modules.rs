//! The page's pure modules (`web/modules/`: error bodies, the bounded trail,
//! the words of the heard list, the language a newcomer starts in, the world
//! projection, the new world view's placing and its one-at-a-time previews)
//! under their own unit tests in `web/tests/`, run by Node's test runner,
//! which `scripts/setup.sh test` installs.

use std::process::Command;

use teachbot_e2e::workspace_root;

#[test]
fn the_page_modules_pass_their_unit_tests_under_node() {
    let web = workspace_root().join("web");
    let output = Command::new("node")
        .args(["--test", "tests/"])
        .current_dir(&web)
        .output()
        .expect("run node (scripts/setup.sh test installs nodejs)");
    let report = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(output.status.success(), "node --test failed:\n{report}");
    // Node's TAP summary: every test passed, and there were some.
    let passed = report
        .lines()
        .find_map(|line| line.strip_prefix("# pass "))
        .and_then(|count| count.trim().parse::<u32>().ok())
        .unwrap_or(0);
    assert!(passed >= 9, "{passed} tests passed:\n{report}");
    assert!(report.contains("# fail 0"), "{report}");
}
