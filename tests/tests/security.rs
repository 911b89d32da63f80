//! Issue 15, "A secured domain (SROS2)": the nodes under DDS Security (rustdds's builtin
//! authentication, access control and AES-GCM encryption) with a keystore made by
//! `launch_scripts/keystore.sh` into the test's temp dir, each node in its own enclave.
//!
//! The pip Fast DDS of the rclpy peer has no DDS Security, so rclpy cannot join a secured
//! domain: it plays the outsider without credentials. Each test has its own
//! `ROS_DOMAIN_ID` and temp dir; a test that needs a control (the same run unsecured, to
//! show that what the secured run must not show is there to be seen) runs it on a domain of
//! its own.

use std::path::{Path, PathBuf};
use std::time::Duration;

use pioneer_tests::{
    Output, Proc, assert_peer_ok, bag_info_count, bin, domains, params_file, peer_python,
    peer_script, root, run, run_peer, stop_recorder,
};

/// Makes a keystore with `enclaves` (space-separated) in `dir/keystore` (the script under
/// test; only the enclaves a test uses, each costs a key, a certificate and a signature).
fn keystore(dir: &Path, enclaves: &str) -> PathBuf {
    let ks = dir.join("keystore");
    let o = run(
        &root().join("launch_scripts/keystore.sh"),
        &[ks.to_str().expect("utf8"), "--enclaves", enclaves],
        0,
        &[],
        Duration::from_secs(120),
    );
    assert!(o.success(), "keystore.sh: {}\n{}", o.stdout, o.stderr);
    ks
}

/// The environment of a secured process (Enforce) in `enclave` of keystore `ks`; empty when
/// `ks` is None (the unsecured control).
fn secured(ks: Option<&Path>, enclave: &str) -> Vec<(String, String)> {
    let Some(ks) = ks else { return Vec::new() };
    vec![
        ("ROS_SECURITY_ENABLE".into(), "true".into()),
        ("ROS_SECURITY_STRATEGY".into(), "Enforce".into()),
        ("ROS_SECURITY_KEYSTORE".into(), ks.display().to_string()),
        ("ROS_SECURITY_ENCLAVE_OVERRIDE".into(), enclave.into()),
    ]
}

fn env_ref(env: &[(String, String)]) -> Vec<(&str, &str)> {
    env.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect()
}

/// Starts node binary `name` with `args`, secured in `enclave` when `ks` is given.
fn node(name: &str, args: &[&str], domain: u16, ks: Option<&Path>, enclave: &str) -> Proc {
    Proc::spawn(
        name,
        &bin(name),
        args,
        domain,
        &env_ref(&secured(ks, enclave)),
    )
}

/// `recorder record -o BAG TOPICS` in the recorder's enclave.
fn recorder(bag: &Path, topics: &[&str], domain: u16, ks: Option<&Path>) -> Proc {
    let mut args = vec!["record", "-o", bag.to_str().expect("utf8")];
    args.extend_from_slice(topics);
    node("recorder", &args, domain, ks, "/recorder")
}

/// How many messages of `topic` the bag holds (0 when the topic is not in it).
fn bag_count(bag: &Path, topic: &str) -> u64 {
    let o = run(
        &bin("recorder"),
        &["info", bag.to_str().expect("utf8")],
        0,
        &[],
        Duration::from_secs(30),
    );
    assert!(o.success(), "recorder info: {}\n{}", o.stdout, o.stderr);
    bag_info_count(&o.stdout, topic).unwrap_or(0)
}

fn one_line(o: &Output) -> &str {
    let text = o.stderr.trim_end();
    assert_eq!(text.lines().count(), 1, "not one line:\n{}", o.stderr);
    text
}

#[test]
fn enforce_refuses_to_start_without_keys_with_one_line_and_permissive_runs_unsecured() {
    let dir = tempfile::tempdir().expect("tmp");
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).expect("dir");
    let domain = domains::SECURE_ENFORCE_REFUSED;
    let env = |strategy: &str, ks: &Path, enclave: &str| -> Vec<(String, String)> {
        vec![
            ("ROS_SECURITY_ENABLE".into(), "true".into()),
            ("ROS_SECURITY_STRATEGY".into(), strategy.into()),
            ("ROS_SECURITY_KEYSTORE".into(), ks.display().to_string()),
            ("ROS_SECURITY_ENCLAVE_OVERRIDE".into(), enclave.into()),
        ]
    };
    let refused = |env: &[(String, String)], args: &[&str]| -> String {
        let o = run(
            &bin("odometry"),
            args,
            domain,
            &env_ref(env),
            Duration::from_secs(30),
        );
        assert_eq!(o.status.and_then(|s| s.code()), Some(2), "{o:?}");
        one_line(&o).to_owned()
    };

    // No enclave directory at all.
    let line = refused(&env("Enforce", &empty, ""), &[]);
    assert!(
        line.starts_with("odometry: error: SECURITY (ROS_SECURITY_STRATEGY=Enforce): enclave /:")
            && line.contains("does not exist"),
        "{line}"
    );
    // The enclave chosen with --enclave, one file missing: the line names it.
    let ks = keystore(dir.path(), "/odometry");
    let odom_dir = ks.join("enclaves/odometry");
    std::fs::remove_file(odom_dir.join("key.pem")).expect("rm key");
    let line = refused(
        &env("Enforce", &ks, ""),
        &["--ros-args", "--enclave", "/odometry"],
    );
    assert!(
        line.contains(&format!(
            "enclave /odometry: key.pem missing in {}",
            odom_dir.display()
        )),
        "{line}"
    );
    // A file that is there but is no key: rustdds refuses it, still in one line.
    std::fs::write(odom_dir.join("key.pem"), "not a key\n").expect("write");
    let line = refused(
        &env("Enforce", &ks, ""),
        &["--ros-args", "--enclave", "/odometry"],
    );
    assert!(
        line.starts_with("odometry: error: DDS: SECURITY:"),
        "{line}"
    );
    // The override names an enclave that is not a ROS name.
    let line = refused(&env("Enforce", &ks, "odometry"), &[]);
    assert!(
        line.contains("enclave 'odometry': expected an absolute name"),
        "{line}"
    );

    // Permissive: the node runs, unsecured, and says so once.
    let mut p = Proc::spawn(
        "odometry",
        &bin("odometry"),
        &[],
        domain,
        &env_ref(&env("Permissive", &empty, "")),
    );
    p.wait_for_stderr("running UNSECURED");
    std::thread::sleep(Duration::from_millis(500));
    assert!(p.is_running(), "{}", p.stderr());
    let (status, clean) = p.stop();
    assert!(
        clean && status.is_some_and(|s| s.success()),
        "{}",
        p.stderr()
    );
    assert_eq!(
        p.stderr().matches("running UNSECURED").count(),
        1,
        "{}",
        p.stderr()
    );
}

/// runtime_probe publishing `probe/odom` with frame id `marker` at 50 Hz and the recorder
/// taking it, while capture.py listens on every interface: returns the capture's JSON and
/// how many probe samples the recorder took.
fn capture_probe(
    domain: u16,
    ks: Option<&Path>,
    marker: &str,
    dir: &Path,
) -> (serde_json::Value, u64) {
    let out = dir.join(format!("capture_{domain}.json"));
    let secs = "10";
    let mut cap = Proc::spawn(
        "capture",
        &peer_python(),
        &[
            peer_script("capture.py").to_str().expect("utf8"),
            "--seconds",
            secs,
            "--out",
            out.to_str().expect("utf8"),
            "--needle",
            marker,
        ],
        domain,
        &[],
    );
    cap.wait_for_stderr("capturing");
    let bag = dir.join(format!("bag_{domain}"));
    let mut rec = recorder(&bag, &["/probe/odom"], domain, ks);
    let frame = format!("frame_id:={marker}");
    let mut probe = node(
        "runtime_probe",
        &["--ros-args", "-p", &frame, "-p", "rate_hz:=50.0"],
        domain,
        ks,
        "/",
    );
    let status = cap.wait_timeout(Duration::from_secs(40));
    assert!(
        status.is_some_and(|s| s.success()),
        "capture: {}",
        cap.stderr()
    );
    assert!(probe.is_running(), "probe: {}", probe.stderr());
    probe.stop();
    stop_recorder(&mut rec);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("capture output"))
            .expect("capture JSON");
    (json, bag_count(&bag, "/probe/odom"))
}

#[test]
fn a_capture_of_the_secured_link_holds_no_plaintext_of_a_known_string_field() {
    let dir = tempfile::tempdir().expect("tmp");
    let ks = keystore(dir.path(), "/ /recorder");
    // A frame id nothing else on the host sends.
    let marker = "secret_frame_7f3a9c";
    let (control, control_taken) =
        capture_probe(domains::SECURE_CAPTURE_CONTROL, None, marker, dir.path());
    assert!(
        control["hits"][marker].as_u64().unwrap_or(0) > 10 && control_taken > 10,
        "the unsecured control must show the frame id in the clear: {control}, {control_taken} taken"
    );
    let (secure, taken) = capture_probe(domains::SECURE_CAPTURE, Some(&ks), marker, dir.path());
    assert!(
        taken > 10,
        "the secured recorder took {taken} probe samples: data did not flow"
    );
    assert_eq!(
        secure["hits"][marker].as_u64(),
        Some(0),
        "plaintext on the secured wire: {secure}"
    );
    assert!(
        secure["udp_packets"].as_u64().unwrap_or(0) > 100,
        "the capture saw the traffic: {secure}"
    );
}

/// velocity_controller and a recorder of `/cmd_vel` and `/goal_pose` (secured with `ks`)
/// while the rclpy outsider publishes both for 8 s: the outsider's JSON and the counts of
/// the two topics in the bag.
fn outsider_run(domain: u16, ks: Option<&Path>, dir: &Path) -> (serde_json::Value, u64, u64) {
    let bag = dir.join(format!("bag_{domain}"));
    let mut rec = recorder(&bag, &["/cmd_vel", "/goal_pose"], domain, ks);
    let pf = params_file("velocity_controller");
    let vc = node(
        "velocity_controller",
        &["--ros-args", "--params-file", &pf],
        domain,
        ks,
        "/velocity_controller",
    );
    let o = run_peer(
        "outsider.py",
        &["--seconds", "8"],
        domain,
        Duration::from_secs(60),
    );
    assert_peer_ok(&o, Some(&vc));
    stop_recorder(&mut rec);
    drop(vc);
    (
        o.json(),
        bag_count(&bag, "/cmd_vel"),
        bag_count(&bag, "/goal_pose"),
    )
}

#[test]
fn an_rclpy_outsider_sees_no_topic_of_ours_and_its_cmd_vel_and_goal_pose_reach_nothing() {
    let dir = tempfile::tempdir().expect("tmp");
    let ks = keystore(dir.path(), "/recorder /velocity_controller");
    let (control, cmd, goal) = outsider_run(domains::SECURE_OUTSIDER_CONTROL, None, dir.path());
    let topics = |j: &serde_json::Value| -> Vec<String> {
        j["topics"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|t| t.as_str().map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default()
    };
    assert!(
        topics(&control).contains(&"/motor_cmd".to_owned())
            && control["matched"]["/cmd_vel"].as_u64() >= Some(1)
            && cmd > 10
            && goal > 10,
        "the unsecured control: the outsider sees our topics and both readers match: \
         {control}, bag /cmd_vel {cmd}, /goal_pose {goal}"
    );
    let (j, cmd, goal) = outsider_run(domains::SECURE_OUTSIDER, Some(&ks), dir.path());
    let own = ["/cmd_vel", "/goal_pose", "/parameter_events", "/rosout"];
    let seen: Vec<String> = topics(&j)
        .into_iter()
        .filter(|t| !own.contains(&t.as_str()))
        .collect();
    assert!(seen.is_empty(), "the outsider saw our topics {seen:?}: {j}");
    assert_eq!(j["matched"]["/cmd_vel"].as_u64(), Some(0), "{j}");
    assert_eq!(j["matched"]["/goal_pose"].as_u64(), Some(0), "{j}");
    assert!(j["sent"].as_u64() > Some(50), "{j}");
    assert_eq!(
        (cmd, goal),
        (0, 0),
        "outsider samples reached a secured reader"
    );
}

/// `bad_sample` publishing 20 zero Twists on `/cmd_vel` from `enclave`.
fn publish_cmd_vel(domain: u16, ks: &Path, enclave: &str) -> Output {
    run(
        &bin("bad_sample"),
        &[
            "--topic",
            "/cmd_vel",
            "--type",
            "geometry_msgs/msg/Twist",
            "--payload",
            &"00".repeat(48),
            "--repeat",
            "20",
            "--wait",
            "6",
        ],
        domain,
        &env_ref(&secured(Some(ks), enclave)),
        Duration::from_secs(60),
    )
}

#[test]
fn an_enclave_without_cmd_vel_in_its_permissions_cannot_publish_it() {
    let dir = tempfile::tempdir().expect("tmp");
    let ks = keystore(dir.path(), "/recorder /sonar /policy_executor");
    let domain = domains::SECURE_NO_PERMISSION;
    let bag = dir.path().join("bag");
    let mut rec = recorder(&bag, &["/cmd_vel"], domain, Some(&ks));
    // The sonar driver's permissions have no rt/cmd_vel: the topic, and so its writer, is
    // refused (by rustdds's access control, before any sample).
    let o = publish_cmd_vel(domain, &ks, "/sonar");
    assert_eq!(o.status.and_then(|s| s.code()), Some(1), "{o:?}");
    let line = one_line(&o);
    assert!(
        line.contains("not allowed by security: Not allowed to create the topic rt/cmd_vel"),
        "{line}"
    );
    // The executor's do: the same publisher then reaches the same secured reader.
    let o = publish_cmd_vel(domain, &ks, "/policy_executor");
    assert!(o.success(), "{o:?}");
    std::thread::sleep(Duration::from_secs(1));
    stop_recorder(&mut rec);
    assert_eq!(bag_count(&bag, "/cmd_vel"), 20, "{}", rec.stderr());
}
