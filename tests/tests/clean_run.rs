//! A clean run is quiet, as with ROS 2's own tools: a node started and stopped with SIGINT,
//! a `recorder record` of it and a `recorder play` of that bag exit 0 and print no WARN or
//! ERROR line (before: `ROS_DISTRO is not set` at every recorder start, rustdds's
//! `Cannot remove Writer … Disconnected` at every exit). Named topics, not `-a`: msgs has no
//! rcl_interfaces/msg/ParameterEvent yet, and `-a` rightly warns that /parameter_events is
//! recorded without a schema.

// Integration tests: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::time::Duration;

use pioneer_tests::{Proc, bin, domains, run};

/// Stops `p` with SIGINT and asserts exit 0 and a quiet stderr.
fn stop_quietly(mut p: Proc) {
    let (status, by_itself) = p.stop();
    let err = p.stderr();
    assert!(
        by_itself && status.is_some_and(|s| s.success()),
        "{}: {status:?}\n{err}",
        p.label()
    );
    assert_quiet(p.label(), &err);
}

fn assert_quiet(label: &str, stderr: &str) {
    let noisy: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("WARN") || l.contains("ERROR"))
        .collect();
    assert!(noisy.is_empty(), "{label} printed:\n{}", noisy.join("\n"));
}

#[test]
fn clean_record_play_and_node_stop_print_no_warning_or_error() {
    let domain = domains::CLEAN_RUN;
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let rec = Proc::node(
        "recorder",
        &[
            "record",
            "-o",
            bag.to_str().unwrap(),
            "/probe/odom",
            "/probe/latched",
            "/probe/range",
            "/rosout",
        ],
        domain,
    );
    rec.wait_for_stderr("recording to");
    let probe = Proc::node("runtime_probe", &[], domain);
    probe.wait_for_stderr("latched done");
    // Time for the recorder to find the probe's topics and record some samples.
    std::thread::sleep(Duration::from_secs(3));
    stop_quietly(probe);
    stop_quietly(rec);
    let info = run(
        &bin("recorder"),
        &["info", bag.to_str().unwrap()],
        domain,
        &[],
        Duration::from_secs(20),
    );
    assert!(
        info.stdout.contains("Topic: /probe/odom"),
        "the bag has the probe's topics:\n{}",
        info.stdout
    );
    assert_quiet("recorder info", &info.stderr);
    let play = run(
        &bin("recorder"),
        &["play", bag.to_str().unwrap(), "--rate", "4"],
        domain,
        &[],
        Duration::from_secs(60),
    );
    assert!(
        play.success(),
        "recorder play: {:?}\n{}",
        play.status,
        play.stderr
    );
    assert_quiet("recorder play", &play.stderr);
}

/// Issue 15, finding 10: under `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` an idle record of
/// 20 s printed `send_message_to_readers: No locators for RtpsReaderProxy` 600 times. A
/// record of an idle domain is quiet, whatever the discovery range.
#[test]
fn an_idle_localhost_record_prints_no_warning() {
    let domain = domains::IDLE_LOCALHOST_RECORD;
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let localhost = [("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")];
    let rec = Proc::spawn(
        "recorder",
        &bin("recorder"),
        &["record", "-o", bag.to_str().unwrap(), "/rosout", "/idle"],
        domain,
        &localhost,
    );
    rec.wait_for_stderr("recording to");
    // A node on the same range comes and goes, so the recorder has readers to talk to.
    let probe = Proc::spawn(
        "runtime_probe",
        &bin("runtime_probe"),
        &[],
        domain,
        &localhost,
    );
    probe.wait_for_stderr("latched done");
    std::thread::sleep(Duration::from_secs(20));
    stop_quietly(probe);
    let err = rec.stderr();
    assert!(
        !err.contains("No locators for"),
        "the recorder printed:\n{err}"
    );
    stop_quietly(rec);
}
