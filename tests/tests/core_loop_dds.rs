//! The runtime's one loop (`node_runtime::CoreLoop`) over real DDS, with a core of the
//! test's own: a service answered later than the call that brought it
//! (`CoreLoop::deferred_service`, as the sim answers `/sim/reset` at its next control
//! period), a subscription served meanwhile (counted by the core itself), the wall-clock
//! wake that answers, and the loop's end on shutdown. The client is the runtime's typed
//! `ServiceClient`. And a core whose wake is always due (the sim stepping unpaced): the
//! loop still takes every input, at most `DRAIN_MAX` between two wakes, and ends on
//! shutdown. And a defective core that asks again for the wake it was just given: the loop
//! does not turn on it without a pause (the core is woken for it once, the defect is
//! logged), and it still answers inputs and ends on shutdown.
//! (rclpy calls the sim's deferred `/sim/reset` in `physical_loop_dds.rs`.)

use std::time::{Duration, Instant};

use msgs::{StringMsg, Time, TriggerRequest, TriggerResponse};
use node_runtime::futures::{FutureExt, StreamExt, select};
use node_runtime::{
    CoreLoop, Invalid, LoopError, NodeParams, NodeRuntime, Pub, RequestId, Sub, Wake, WireError,
    qos, smol,
};
use pioneer_node::{Log, NodeCore};
use pioneer_tests::domains;
use serde::{Deserialize, Serialize};

/// How long the core holds a request before it answers it [wall].
const HOLD: Duration = Duration::from_millis(300);

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct NoParams {}

impl NodeParams for NoParams {
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

enum In {
    Ping(StringMsg),
    Later(RequestId),
}

#[derive(Debug)]
enum Out {
    Pong(StringMsg),
    Later(RequestId, TriggerResponse),
    Log(Log),
}

pioneer_node::log_variant!(Out);

impl Out {
    fn later(&self) -> Option<(RequestId, TriggerResponse)> {
        match self {
            Out::Later(id, r) => Some((*id, r.clone())),
            _ => None,
        }
    }
}

/// Holds each `~/later` request for [`HOLD`], answering pings meanwhile; the answer says
/// how many pings came while it waited.
#[derive(Default)]
struct Holder {
    /// Each request waiting: its id, when it is answered, the pings taken before it came.
    waiting: Vec<(RequestId, Instant, u32)>,
    pings: u32,
}

impl NodeCore for Holder {
    type Input = In;
    type Output = Out;
    type Error = std::convert::Infallible;

    fn on(&mut self, input: In, _now: Time) -> Result<Vec<Out>, Self::Error> {
        Ok(match input {
            In::Ping(m) => {
                self.pings += 1;
                vec![Out::Pong(StringMsg {
                    data: format!("pong {}", m.data),
                })]
            }
            In::Later(id) => {
                self.waiting.push((id, Instant::now() + HOLD, self.pings));
                Vec::new()
            }
        })
    }

    fn wake(&self) -> Option<Wake> {
        self.waiting
            .iter()
            .map(|(_, at, _)| *at)
            .min()
            .map(Wake::Wall)
    }

    fn on_wake(&mut self, _now: Time) -> Result<Vec<Out>, Self::Error> {
        let now = Instant::now();
        let (due, rest): (Vec<_>, Vec<_>) =
            self.waiting.drain(..).partition(|(_, at, _)| *at <= now);
        self.waiting = rest;
        Ok(due
            .into_iter()
            .map(|(id, _, before)| {
                Out::Later(
                    id,
                    TriggerResponse {
                        success: true,
                        message: format!(
                            "answered at a wake; {} pings while held",
                            self.pings - before
                        ),
                    },
                )
            })
            .collect())
    }

    fn stop(&mut self, _now: Time) -> Vec<Out> {
        vec![Out::Log(Log::Info(format!(
            "holder stops with {} requests waiting",
            self.waiting.len()
        )))]
    }
}

fn node(name: &str, domain: u16) -> NodeRuntime<NoParams> {
    NodeRuntime::init_on_domain(name, vec![name.to_owned()], domain)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The server's side: `ping` read with a history of `depth`, `pong` published.
fn server_ends(n: &mut NodeRuntime<NoParams>, depth: usize) -> (Sub<StringMsg>, Pub<StringMsg>) {
    let ping = n.subscription("ping", qos::reliable(depth)).expect("ping");
    let pong = n.publisher("pong", qos::reliable(10)).expect("pong");
    (ping, pong)
}

/// The client's side: `ping` published with a history of `depth`, `pong` read.
fn client_ends(n: &mut NodeRuntime<NoParams>, depth: usize) -> (Pub<StringMsg>, Sub<StringMsg>) {
    let ping = n.publisher("ping", qos::reliable(depth)).expect("ping");
    let pong = n.subscription("pong", qos::reliable(10)).expect("pong");
    (ping, pong)
}

/// What a test core's loop publishes: its pongs (the loop takes out the responses and the
/// log lines itself).
fn pongs_on(pong: &Pub<StringMsg>) -> impl FnMut(Out) -> Result<(), WireError> + '_ {
    move |o| match o {
        Out::Pong(m) => pong.publish(m),
        Out::Later(..) | Out::Log(_) => Ok(()),
    }
}

#[test]
fn a_deferred_service_is_answered_at_a_later_wake_while_the_loop_serves_other_inputs() {
    let d = domains::CORE_LOOP;
    let (tx, rx) = std::sync::mpsc::channel();
    let server = std::thread::spawn(move || -> Result<(), String> {
        let mut n = node("holder", d);
        let (ping, pong) = server_ends(&mut n, 10);
        let later = n
            .service_server::<TriggerRequest, TriggerResponse>("~/later", "std_srvs", "Trigger")
            .expect("~/later");
        tx.send(n.shutdown().clone()).expect("the test waits");
        let mut core = Holder::default();
        let mut wiring = CoreLoop::new(&n);
        wiring.input(&ping, In::Ping).deferred_service(
            &later,
            |id, _request| In::Later(id),
            Out::later,
        );
        let ran: Result<(), LoopError> = smol::block_on(wiring.run(&mut core, pongs_on(&pong)));
        ran.map_err(|e| e.to_string())
    });
    let shutdown = rx.recv().expect("the server node started");

    let mut client_node = node("asker", d);
    let (ping, pong) = client_ends(&mut client_node, 10);
    let later = client_node
        .service_client::<TriggerRequest, TriggerResponse>("/holder/later", "std_srvs", "Trigger")
        .expect("client");
    // Pings every 50 ms; the call asked again every 2 s until the server has matched.
    let answered = smol::block_on(async {
        let mut n = 0u32;
        let mut tick = smol::Timer::interval(Duration::from_millis(50));
        for _ in 0..15 {
            // The pongs that come while this call waits.
            let mut pongs = Vec::new();
            let t0 = Instant::now();
            let mut call = std::pin::pin!(later.call(TriggerRequest::default()).fuse());
            let mut deadline = FutureExt::fuse(smol::Timer::after(Duration::from_secs(2)));
            loop {
                select! {
                    r = call => return Some((r, t0.elapsed(), pongs)),
                    m = pong.recv().fuse() => pongs.push(m.expect("pong").data),
                    _ = tick.next().fuse() => {
                        n += 1;
                        ping.publish(StringMsg { data: n.to_string() }).expect("ping");
                    }
                    _ = deadline => break,
                }
            }
        }
        None
    });
    shutdown.request();
    let ended = server.join().expect("the server's thread");
    let (resp, waited, pongs) = answered
        .unwrap_or_else(|| panic!("no answer from /holder/later in 15 calls; the loop: {ended:?}"));
    let resp = resp.expect("no error of the client's DDS stack");
    assert!(resp.success);
    assert!(
        waited >= HOLD,
        "answered after {waited:?}, not at the wake {HOLD:?} later"
    );
    // The loop took the pings while the request waited (counted by the core: about 6 in
    // 300 ms at one per 50 ms), and answered at the wake.
    let held_pings: u32 = resp
        .message
        .strip_prefix("answered at a wake; ")
        .and_then(|m| m.strip_suffix(" pings while held"))
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{}", resp.message));
    assert!(held_pings >= 2, "{}", resp.message);
    assert!(!pongs.is_empty(), "no pong came while the request waited");
    assert_eq!(ended, Ok(()), "the loop ends on shutdown");
    println!(
        "~/later answered after {waited:?} ({}); {} pongs meanwhile",
        resp.message,
        pongs.len()
    );
    drop(client_node);
}

/// Pings sent at once after the greeting.
const BURST: u32 = 500;

/// How long the stepper's first wake after the greeting takes [wall]: a long physics step,
/// during which the burst arrives and waits (500 samples over loopback take milliseconds).
const LONG_STEP: Duration = Duration::from_secs(2);

/// A core whose wake is always due, as the sim's stepping unpaced: it counts its wakes and
/// the pings given to it between two wakes, and answers `hello` and `end` (with its counts).
#[derive(Default)]
struct Stepper {
    wakes: u64,
    /// Inputs taken since the last wake, and the most ever taken between two wakes.
    since_wake: usize,
    most_between: usize,
    /// Pings and wakes since `hello` (the burst's).
    greeted: bool,
    pings: u32,
    wakes_since_hello: u64,
    /// The long step after the greeting is still to come.
    long_step_due: bool,
}

impl NodeCore for Stepper {
    type Input = In;
    type Output = Out;
    type Error = std::convert::Infallible;

    fn on(&mut self, input: In, _now: Time) -> Result<Vec<Out>, Self::Error> {
        let In::Ping(m) = input else {
            return Ok(Vec::new());
        };
        self.since_wake += 1;
        self.most_between = self.most_between.max(self.since_wake);
        Ok(match m.data.as_str() {
            "hello" => {
                (self.greeted, self.pings, self.wakes_since_hello) = (true, 0, 0);
                self.long_step_due = true;
                vec![Out::Pong(StringMsg {
                    data: "hello".into(),
                })]
            }
            "end" => vec![Out::Pong(StringMsg {
                data: format!(
                    "{} {} {} {}",
                    self.pings, self.wakes_since_hello, self.most_between, self.wakes
                ),
            })],
            _ => {
                self.pings += u32::from(self.greeted);
                Vec::new()
            }
        })
    }

    fn wake(&self) -> Option<Wake> {
        Some(Wake::Wall(Instant::now()))
    }

    fn on_wake(&mut self, _now: Time) -> Result<Vec<Out>, Self::Error> {
        if std::mem::take(&mut self.long_step_due) {
            std::thread::sleep(LONG_STEP);
        }
        self.wakes += 1;
        self.wakes_since_hello += u64::from(self.greeted);
        self.since_wake = 0;
        Ok(Vec::new())
    }
}

#[test]
fn a_wake_always_due_still_takes_every_input_at_most_drain_max_between_wakes_and_stops() {
    let d = domains::CORE_LOOP_DUE;
    let (tx, rx) = std::sync::mpsc::channel();
    let server = std::thread::spawn(move || -> Result<(), String> {
        let mut n = node("stepper", d);
        let (ping, pong) = server_ends(&mut n, 2 * BURST as usize);
        tx.send(n.shutdown().clone()).expect("the test waits");
        let mut core = Stepper::default();
        let mut wiring = CoreLoop::new(&n);
        wiring.input(&ping, In::Ping);
        let ran: Result<(), LoopError> = smol::block_on(wiring.run(&mut core, pongs_on(&pong)));
        ran.map_err(|e| e.to_string())
    });
    let shutdown = rx.recv().expect("the server node started");

    let mut client_node = node("burster", d);
    let (ping, pong) = client_ends(&mut client_node, 2 * BURST as usize);
    let say = |s: &str| {
        ping.publish(StringMsg { data: s.into() }).expect("ping");
    };
    // The first pong that `want` accepts within `within` (the greetings sent before the
    // stepper matched are answered too, later).
    let heard = |want: fn(&str) -> bool, within: Duration| {
        smol::block_on(async {
            let mut deadline = FutureExt::fuse(smol::Timer::after(within));
            loop {
                select! {
                    m = pong.recv().fuse() => {
                        let m = m.expect("pong").data;
                        if want(&m) {
                            return Some(m);
                        }
                    }
                    _ = deadline => return None,
                }
            }
        })
    };
    // Greet every 200 ms until the stepper has matched and answers.
    let greeted = (0..100).any(|_| {
        say("hello");
        heard(|m| m == "hello", Duration::from_millis(200)).is_some()
    });
    assert!(greeted, "the stepper never answered hello");
    for i in 1..=BURST {
        say(&i.to_string());
    }
    say("end");
    let counts = heard(|m| m != "hello", Duration::from_secs(20)).expect("no answer to end");
    let stop_asked = Instant::now();
    shutdown.request();
    let ended = server.join().expect("the server's thread");
    let stopped_in = stop_asked.elapsed();
    let n: Vec<u64> = counts
        .split(' ')
        .map(|x| x.parse().unwrap_or_else(|_| panic!("{counts}")))
        .collect();
    let [pings, wakes_during, most_between, wakes] = n[..] else {
        panic!("{counts}")
    };
    // Every ping was taken, although the core's wake was due at every turn of the loop.
    assert_eq!(pings, u64::from(BURST), "{counts}");
    // The wakes went on among them: never more than DRAIN_MAX inputs between two, and
    // exactly that many after the long step, when the burst was waiting.
    assert_eq!(
        most_between,
        node_runtime::DRAIN_MAX as u64,
        "the most inputs between two wakes ({counts})"
    );
    // A loop whose wake is always due still ends on shutdown (the join above returned).
    assert_eq!(ended, Ok(()), "the loop ends on shutdown");
    println!(
        "{pings} pings taken with {wakes_during} wakes among them (at most {most_between} between two); {wakes} wakes in all; stopped {stopped_in:?} after the request"
    );
    drop(client_node);
}

/// A defective core: it always asks for the same wake, an instant in the past, and counts
/// the times it is woken; a ping is answered with that count.
struct SameWake {
    at: Instant,
    wakes: u64,
}

impl NodeCore for SameWake {
    type Input = In;
    type Output = Out;
    type Error = std::convert::Infallible;

    fn on(&mut self, input: In, _now: Time) -> Result<Vec<Out>, Self::Error> {
        Ok(match input {
            In::Ping(_) => vec![Out::Pong(StringMsg {
                data: self.wakes.to_string(),
            })],
            In::Later(_) => Vec::new(),
        })
    }

    fn wake(&self) -> Option<Wake> {
        Some(Wake::Wall(self.at))
    }

    fn on_wake(&mut self, _now: Time) -> Result<Vec<Out>, Self::Error> {
        self.wakes += 1;
        Ok(Vec::new())
    }
}

#[test]
fn a_core_asking_again_for_the_wake_it_was_given_is_woken_once_and_still_served() {
    let d = domains::CORE_LOOP_SPENT_WAKE;
    let (tx, rx) = std::sync::mpsc::channel();
    let server = std::thread::spawn(move || -> Result<u64, String> {
        let mut n = node("same_wake", d);
        let (ping, pong) = server_ends(&mut n, 10);
        tx.send(n.shutdown().clone()).expect("the test waits");
        let mut core = SameWake {
            at: Instant::now(),
            wakes: 0,
        };
        let mut wiring = CoreLoop::new(&n);
        wiring.input(&ping, In::Ping);
        smol::block_on(wiring.run(&mut core, pongs_on(&pong))).map_err(|e| e.to_string())?;
        Ok(core.wakes)
    });
    let shutdown = rx.recv().expect("the server node started");
    let mut client_node = node("asker_of_wakes", d);
    let (ping, pong) = client_ends(&mut client_node, 10);
    // Ping every 200 ms until the core answers (it has matched), then wait 1 s and ask again.
    let ask = || {
        smol::block_on(async {
            for _ in 0..100 {
                ping.publish(StringMsg { data: "n?".into() }).expect("ping");
                let mut t = FutureExt::fuse(smol::Timer::after(Duration::from_millis(200)));
                select! {
                    m = pong.recv().fuse() => return Some(m.expect("pong").data),
                    _ = t => {}
                }
            }
            None
        })
    };
    let first = ask().expect("the core never answered");
    std::thread::sleep(Duration::from_secs(1));
    let later = ask().expect("the core stopped answering");
    shutdown.request();
    let wakes = server
        .join()
        .expect("the server's thread")
        .expect("the loop ends on shutdown");
    // A loop that turned on the wake would have woken the core millions of times.
    assert_eq!((first.as_str(), later.as_str()), ("1", "1"), "woken once");
    assert_eq!(wakes, 1);
    drop(client_node);
}
