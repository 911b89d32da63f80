//! The six rcl_interfaces parameter services (`~/list_parameters`, `~/get_parameters`,
//! `~/get_parameter_types`, `~/describe_parameters`, `~/set_parameters`,
//! `~/set_parameters_atomically`) and `/parameter_events`, served from the node's own
//! [`ParamTable`] so that rclpy's parameter client and `ros2 param` see exactly the
//! declared, typed, validated parameters.
//!
//! ros2-client can serve parameters from its Spinner, but that Spinner also subscribes
//! `/clock` as builtin_interfaces/msg/Time, which puts a second, wrong type on `/clock` in
//! every graph our nodes join (`ros2 topic list -t` then shows two types and `ros2 topic
//! echo /clock` refuses). So the runtime runs no Spinner and serves parameters here.

use std::sync::{Arc, Mutex, RwLock};

use futures::{FutureExt, StreamExt};
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{MessageTypeName, Name, Server, ServiceMapping, ServiceTypeName};

use crate::params::{
    NodeParams, ParamError, ParamTable, ParamValue, RUNTIME_PARAMS, Source, is_runtime_param,
};
use crate::qos;
use crate::shutdown::Shutdown;

/// What the services share with the node.
pub(crate) struct Shared<P: NodeParams> {
    pub table: Mutex<ParamTable>,
    pub params: RwLock<P>,
    pub updates: async_channel::Sender<P>,
    pub fqn: String,
}

fn to_raw(v: Option<&ParamValue>) -> raw::ParameterValue {
    let mut r = raw::ParameterValue {
        ptype: raw::ParameterType::NOT_SET,
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: vec![],
        bool_array: vec![],
        int_array: vec![],
        double_array: vec![],
        string_array: vec![],
    };
    match v {
        None => {}
        Some(ParamValue::Bool(b)) => (r.ptype, r.boolean_value) = (raw::ParameterType::BOOL, *b),
        Some(ParamValue::Int(i)) => (r.ptype, r.int_value) = (raw::ParameterType::INTEGER, *i),
        Some(ParamValue::Double(d)) => (r.ptype, r.double_value) = (raw::ParameterType::DOUBLE, *d),
        Some(ParamValue::Str(s)) => {
            (r.ptype, r.string_value) = (raw::ParameterType::STRING, s.clone())
        }
        Some(ParamValue::BoolArray(a)) => {
            (r.ptype, r.bool_array) = (raw::ParameterType::BOOL_ARRAY, a.clone())
        }
        Some(ParamValue::IntArray(a)) => {
            (r.ptype, r.int_array) = (raw::ParameterType::INTEGER_ARRAY, a.clone())
        }
        Some(ParamValue::DoubleArray(a)) => {
            (r.ptype, r.double_array) = (raw::ParameterType::DOUBLE_ARRAY, a.clone())
        }
        Some(ParamValue::StrArray(a)) => {
            (r.ptype, r.string_array) = (raw::ParameterType::STRING_ARRAY, a.clone())
        }
    }
    r
}

/// Why a `set_parameters` call (of one parameter, or of all of an atomic one) is refused;
/// the text is the reply's `reason`.
#[derive(Debug, PartialEq, thiserror::Error)]
enum SetParamError {
    /// `NOT_SET`: rclcpp undeclares with it; this node's parameters are declared for good.
    #[error("parameters cannot be undeclared")]
    Undeclare,
    /// A type code this node has no parameter of (byte arrays, or not a ROS 2 type).
    #[error("parameter type {0} is not used by this node")]
    UnusedType(u8),
    /// A thread panicked holding the table.
    #[error("parameter table poisoned")]
    Poisoned,
    /// A key the node reads at start only.
    #[error(
        "parameter '{name}' is read-only: {node} reads it at start only; restart the node with -p {name}:=<value>"
    )]
    ReadOnly {
        /// The key.
        name: String,
        /// The node's fully qualified name.
        node: String,
    },
    /// An unknown key, a type change or a value `validate` refuses.
    #[error(transparent)]
    Param(#[from] ParamError),
}

fn from_raw(r: &raw::ParameterValue) -> Result<ParamValue, SetParamError> {
    Ok(match r.ptype {
        raw::ParameterType::BOOL => ParamValue::Bool(r.boolean_value),
        raw::ParameterType::INTEGER => ParamValue::Int(r.int_value),
        raw::ParameterType::DOUBLE => ParamValue::Double(r.double_value),
        raw::ParameterType::STRING => ParamValue::Str(r.string_value.clone()),
        raw::ParameterType::BOOL_ARRAY => ParamValue::BoolArray(r.bool_array.clone()),
        raw::ParameterType::INTEGER_ARRAY => ParamValue::IntArray(r.int_array.clone()),
        raw::ParameterType::DOUBLE_ARRAY => ParamValue::DoubleArray(r.double_array.clone()),
        raw::ParameterType::STRING_ARRAY => ParamValue::StrArray(r.string_array.clone()),
        raw::ParameterType::NOT_SET => return Err(SetParamError::Undeclare),
        other => return Err(SetParamError::UnusedType(other)),
    })
}

impl<P: NodeParams> Shared<P> {
    /// Validates `changes` together against a copy of the table; on success applies them
    /// and publishes the new `P` to the node. Returns the changed (name, value) pairs.
    fn apply(
        &self,
        changes: &[(String, ParamValue)],
    ) -> Result<Vec<(String, ParamValue)>, SetParamError> {
        let mut table = self.table.lock().map_err(|_| SetParamError::Poisoned)?;
        let mut candidate = table.clone();
        for (name, value) in changes {
            // A key the node only reads at start is read-only (as its descriptor says): an
            // accepted set that changed nothing would tell the user a lie.
            if table.get(name).is_some() && read_only::<P>(name) {
                return Err(SetParamError::ReadOnly {
                    name: name.clone(),
                    node: self.fqn.clone(),
                });
            }
            candidate.set(name, value, Source::Service, &self.fqn, true)?;
        }
        let p = candidate.to_params::<P>()?;
        let applied = changes
            .iter()
            .filter_map(|(n, _)| candidate.get(n).map(|v| (n.clone(), v.clone())))
            .collect();
        *table = candidate;
        if let Ok(mut current) = self.params.write() {
            *current = p.clone();
        }
        let _ = self.updates.try_send(p);
        Ok(applied)
    }

    fn list(&self, prefixes: &[String], depth: u64) -> raw_list::Result {
        let table = self.table.lock().map(|t| t.clone());
        let mut names = Vec::new();
        let mut found_prefixes: Vec<String> = Vec::new();
        if let Ok(table) = table {
            for (name, _) in table.iter() {
                let dots = name.matches('.').count() as u64;
                let within = depth == 0 || dots < depth;
                let matches = if prefixes.is_empty() {
                    within
                } else {
                    prefixes.iter().any(|p| {
                        name == p
                            || name
                                .strip_prefix(p.as_str())
                                .and_then(|r| r.strip_prefix('.'))
                                .is_some_and(|rest| {
                                    depth == 0 || (rest.matches('.').count() as u64) < depth
                                })
                    })
                };
                if matches {
                    names.push(name.to_owned());
                    if let Some((prefix, _)) = name.rsplit_once('.')
                        && !found_prefixes.iter().any(|f| f == prefix)
                    {
                        found_prefixes.push(prefix.to_owned());
                    }
                }
            }
        }
        rcl::ListParametersResult {
            names,
            prefixes: found_prefixes,
        }
    }

    fn describe(&self, names: &[String]) -> Vec<raw::ParameterDescriptor> {
        let table = self.table.lock().map(|t| t.clone()).ok();
        names
            .iter()
            .map(|n| {
                let v = table.as_ref().and_then(|t| t.get(n).cloned());
                raw::ParameterDescriptor {
                    name: n.clone(),
                    r#type: to_raw(v.as_ref()).ptype,
                    description: RUNTIME_PARAMS
                        .iter()
                        .find(|(k, _)| k == n)
                        .map_or_else(|| P::describe(n).unwrap_or(""), |(_, d)| *d)
                        .to_owned(),
                    additional_constraints: String::new(),
                    read_only: read_only::<P>(n),
                    dynamic_typing: false,
                    floating_point_range: vec![],
                    integer_range: vec![],
                }
            })
            .collect()
    }
}

/// The runtime's own keys (`use_sim_time`, `frame_prefix`: chosen at start) and every key
/// the node does not apply while running.
fn read_only<P: NodeParams>(key: &str) -> bool {
    is_runtime_param(key) || !P::applied_at_run_time(key)
}

mod raw_list {
    pub type Result = super::rcl::ListParametersResult;
}

type Srv<Q, R> = Server<Q, R>;

/// Why the parameter services could not be made (the node stops with `DDS: ` and this).
#[derive(Debug, thiserror::Error)]
pub(crate) enum ParamServicesError {
    /// A service name `FQN/name` that does not parse, or a server DDS refuses.
    #[error("{name}: {reason}")]
    Server {
        /// The service's full name.
        name: String,
        /// ros2-client's reason.
        reason: String,
    },
    /// `/parameter_events` does not parse as a name (ros2-client's reason).
    #[error("{0}")]
    EventsName(String),
    /// DDS refuses the `/parameter_events` topic or its publisher (ros2-client's reason).
    #[error("/parameter_events: {0}")]
    Events(String),
}

/// The six servers and the event publisher.
pub(crate) struct ParamServices {
    list: Srv<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    get: Srv<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    types: Srv<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    describe: Srv<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
    set: Srv<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    set_atomic: Srv<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    events: ros2_client::Publisher<raw::ParameterEvent>,
}

impl ParamServices {
    /// Creates the services under the node's fully qualified name.
    pub(crate) fn create(
        node: &mut ros2_client::Node,
        fqn: &str,
    ) -> Result<ParamServices, ParamServicesError> {
        fn server<Q, R>(
            node: &mut ros2_client::Node,
            fqn: &str,
            name: &str,
            ty: &str,
        ) -> Result<Srv<Q, R>, ParamServicesError>
        where
            Q: ros2_client::Message + Clone + 'static,
            R: ros2_client::Message + 'static,
        {
            let full = format!("{fqn}/{name}");
            let refused = |reason: String| ParamServicesError::Server {
                name: full.clone(),
                reason,
            };
            let n = Name::parse(&full).map_err(|e| refused(format!("{e:?}")))?;
            node.create_server::<Q, R>(
                ServiceMapping::Enhanced,
                &n,
                &ServiceTypeName::new("rcl_interfaces", ty),
                qos::services(),
                qos::services(),
            )
            .map_err(|e| refused(format!("{e:?}")))
        }
        let events_topic = node
            .create_topic(
                &Name::parse("/parameter_events")
                    .map_err(|e| ParamServicesError::EventsName(format!("{e:?}")))?,
                MessageTypeName::new("rcl_interfaces", "ParameterEvent"),
                &qos::reliable(1000),
            )
            .map_err(|e| ParamServicesError::Events(format!("{e:?}")))?;
        Ok(ParamServices {
            list: server(node, fqn, "list_parameters", "ListParameters")?,
            get: server(node, fqn, "get_parameters", "GetParameters")?,
            types: server(node, fqn, "get_parameter_types", "GetParameterTypes")?,
            describe: server(node, fqn, "describe_parameters", "DescribeParameters")?,
            set: server(node, fqn, "set_parameters", "SetParameters")?,
            set_atomic: server(
                node,
                fqn,
                "set_parameters_atomically",
                "SetParametersAtomically",
            )?,
            events: node
                .create_publisher(&events_topic, Some(qos::reliable(1000)))
                .map_err(|e| ParamServicesError::Events(format!("{e:?}")))?,
        })
    }

    /// Serves requests until `shutdown`.
    ///
    /// Replies are written without waiting: a reply that a client never acknowledges (it
    /// left, or its reader cannot take the sample) must not hold up the answers to every
    /// other request, as an awaited write did.
    pub(crate) async fn serve<P: NodeParams>(
        self,
        shared: Arc<Shared<P>>,
        shutdown: Shutdown,
        clock: crate::Clock,
        log: crate::Logger,
    ) {
        let list = self.list.receive_request_stream();
        let get = self.get.receive_request_stream();
        let types = self.types.receive_request_stream();
        let describe = self.describe.receive_request_stream();
        let set = self.set.receive_request_stream();
        let set_atomic = self.set_atomic.receive_request_stream();
        futures::pin_mut!(list, get, types, describe, set, set_atomic);
        let stop = shutdown.wait().fuse();
        futures::pin_mut!(stop);
        let event = |changed: Vec<(String, ParamValue)>| {
            let t = clock.now();
            let _ = self.events.publish(raw::ParameterEvent {
                stamp: ros2_client::builtin_interfaces::Time::new(t.sec, t.nanosec),
                node: shared.fqn.clone(),
                new_parameters: vec![],
                changed_parameters: changed
                    .into_iter()
                    .map(|(name, v)| raw::Parameter {
                        name,
                        value: to_raw(Some(&v)),
                    })
                    .collect(),
                deleted_parameters: vec![],
            });
        };
        let mut replied = ReplyErrors::default();
        loop {
            futures::select! {
                r = list.select_next_some() => if let Ok((id, req)) = r {
                    let result = shared.list(&req.prefixes, req.depth);
                    replied.outcome(&log, "list", self.list.send_response(id, rcl::ListParametersResponse { result }));
                },
                r = get.select_next_some() => if let Ok((id, req)) = r {
                    let table = shared.table.lock().map(|t| t.clone()).ok();
                    let values = req.names.iter().map(|n| to_raw(table.as_ref().and_then(|t| t.get(n)))).collect();
                    replied.outcome(&log, "get", self.get.send_response(id, rcl::GetParametersResponse { values }));
                },
                r = types.select_next_some() => if let Ok((id, req)) = r {
                    let table = shared.table.lock().map(|t| t.clone()).ok();
                    let values = req.names.iter().map(|n| to_raw(table.as_ref().and_then(|t| t.get(n))).ptype).collect();
                    replied.outcome(&log, "types", self.types.send_response(id, rcl::GetParameterTypesResponse { values }));
                },
                r = describe.select_next_some() => if let Ok((id, req)) = r {
                    let values = shared.describe(&req.names);
                    replied.outcome(&log, "describe", self.describe.send_response(id, rcl::DescribeParametersResponse { values }));
                },
                r = set.select_next_some() => if let Ok((id, req)) = r {
                    // Each parameter of a set_parameters call is accepted or refused alone.
                    let mut results = Vec::new();
                    for p in &req.parameter {
                        let outcome = from_raw(&p.value).and_then(|v| shared.apply(&[(p.name.clone(), v)]));
                        match outcome {
                            Ok(changed) => {
                                event(changed);
                                results.push(raw::SetParametersResult { successful: true, reason: String::new() });
                            }
                            Err(e) => results.push(raw::SetParametersResult { successful: false, reason: e.to_string() }),
                        }
                    }
                    replied.outcome(&log, "set", self.set.send_response(id, rcl::SetParametersResponse { results }));
                },
                r = set_atomic.select_next_some() => if let Ok((id, req)) = r {
                    let changes: Result<Vec<_>, SetParamError> = req.parameter.iter()
                        .map(|p| from_raw(&p.value).map(|v| (p.name.clone(), v)))
                        .collect();
                    let result = match changes.and_then(|c| shared.apply(&c)) {
                        Ok(changed) => {
                            event(changed);
                            raw::SetParametersResult { successful: true, reason: String::new() }
                        }
                        Err(e) => raw::SetParametersResult { successful: false, reason: e.to_string() },
                    };
                    replied.outcome(&log, "set_atomic", self.set_atomic.send_response(id, rcl::SetParametersAtomicallyResponse { result }));
                },
                () = stop => break,
            }
        }
    }
}

/// Reply write errors, logged once per streak (a client that keeps failing would otherwise
/// print one line per request).
#[derive(Default)]
struct ReplyErrors {
    failed_in_a_row: u64,
}

impl ReplyErrors {
    fn outcome<E: std::fmt::Debug>(
        &mut self,
        log: &crate::Logger,
        service: &str,
        r: Result<(), E>,
    ) {
        match r {
            Ok(()) => {
                if self.failed_in_a_row > 1 {
                    log.info(format!(
                        "parameter service replies work again after {} failed",
                        self.failed_in_a_row
                    ));
                }
                self.failed_in_a_row = 0;
            }
            Err(e) => {
                self.failed_in_a_row += 1;
                if self.failed_in_a_row == 1 {
                    log.warn(format!("{service}: reply not sent: {e:?}"));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Invalid, USE_SIM_TIME, check_range};
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Demo {
        gain: f64,
        rate_hz: f64,
    }
    impl Default for Demo {
        fn default() -> Self {
            Demo {
                gain: 1.0,
                rate_hz: 10.0,
            }
        }
    }
    impl NodeParams for Demo {
        fn validate(&self) -> Result<(), Invalid> {
            check_range("gain", self.gain, 0.0, 100.0)
        }
        fn applied_at_run_time(key: &str) -> bool {
            key == "gain"
        }
    }

    fn shared() -> (Shared<Demo>, async_channel::Receiver<Demo>) {
        let (tx, rx) = async_channel::unbounded();
        let shared = Shared {
            table: Mutex::new(ParamTable::defaults::<Demo>()),
            params: RwLock::new(Demo::default()),
            updates: tx,
            fqn: "/demo".into(),
        };
        (shared, rx)
    }

    #[test]
    fn a_run_time_key_is_applied_and_sent_to_the_node() {
        let (s, rx) = shared();
        let changed = s.apply(&[("gain".into(), ParamValue::Double(3.0))]);
        assert_eq!(changed, Ok(vec![("gain".into(), ParamValue::Double(3.0))]));
        assert_eq!(rx.try_recv().map(|p| p.gain), Ok(3.0));
    }

    #[test]
    fn read_only_keys_are_refused_and_described_read_only() {
        let (s, rx) = shared();
        for key in ["rate_hz", USE_SIM_TIME] {
            let value = if key == USE_SIM_TIME {
                ParamValue::Bool(true)
            } else {
                ParamValue::Double(20.0)
            };
            let e = s.apply(&[(key.into(), value)]).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!(
                    "parameter '{key}' is read-only: /demo reads it at start only; restart the node with -p {key}:=<value>"
                )
            );
        }
        assert!(rx.try_recv().is_err(), "a refused set reached the node");
        let d = s.describe(&["gain".into(), "rate_hz".into(), USE_SIM_TIME.into()]);
        let flags: Vec<bool> = d.iter().map(|d| d.read_only).collect();
        assert_eq!(flags, [false, true, true]);
        assert_eq!(
            s.table.lock().unwrap().get("rate_hz"),
            Some(&ParamValue::Double(10.0))
        );
    }

    #[test]
    fn an_atomic_set_with_one_bad_value_changes_nothing() {
        let (s, _rx) = shared();
        let e = s.apply(&[
            ("gain".into(), ParamValue::Double(3.0)),
            ("gain".into(), ParamValue::Int(4)),
        ]);
        assert!(e.unwrap_err().to_string().contains("not allowed"));
        assert_eq!(
            s.table.lock().unwrap().get("gain"),
            Some(&ParamValue::Double(1.0))
        );
    }

    #[test]
    fn an_undeclare_or_a_byte_array_is_refused_with_the_reply_text() {
        let with_type = |ptype| raw::ParameterValue {
            ptype,
            ..to_raw(None)
        };
        let why = |ptype| from_raw(&with_type(ptype)).unwrap_err().to_string();
        assert_eq!(
            why(raw::ParameterType::NOT_SET),
            "parameters cannot be undeclared"
        );
        assert_eq!(
            why(raw::ParameterType::BYTE_ARRAY),
            "parameter type 5 is not used by this node"
        );
        assert_eq!(
            from_raw(&to_raw(Some(&ParamValue::Double(2.5)))),
            Ok(ParamValue::Double(2.5))
        );
    }
}
