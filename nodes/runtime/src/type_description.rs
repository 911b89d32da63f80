//! `~/get_type_description` (type_description_interfaces/srv/GetTypeDescription, REP 2011):
//! the description of every message type the node publishes or subscribes, looked up by
//! its `RIHS01_` hash as rcl's node type cache does, with the `.msg` source on request.
//!
//! The descriptions and hashes come from the types' own definitions
//! ([`msgs::type_description`]); they equal the ones rosidl generates (tests/tests/type_hash.rs).
//! The hashes cannot be put in the endpoints' USER_DATA (rustdds 0.15.1 sends none; README,
//! "Known limits"), so this service is where a Jazzy tool can read them.

use std::sync::{Arc, Mutex};

use futures::{FutureExt, StreamExt};
use msgs::type_description::TypeDesc;
use msgs::{GetTypeDescriptionRequest, GetTypeDescriptionResponse, TypeInfo, TypeSource};

use crate::log::Logger;
use crate::node::ServiceServer;
use crate::shutdown::Shutdown;

/// The types a node uses, with their descriptions and hashes.
#[derive(Default)]
pub(crate) struct TypeRegistry {
    types: Mutex<Vec<(String, &'static TypeInfo, TypeDesc)>>,
}

impl TypeRegistry {
    /// Records `info` (once) with its description and hash, and those of its nested types.
    pub(crate) fn register(&self, info: &'static TypeInfo) {
        let Ok(mut types) = self.types.lock() else {
            return;
        };
        if types
            .iter()
            .any(|(_, t, _)| t.full_name() == info.full_name())
        {
            return;
        }
        // Every type of ours describes (tests/tests/type_hash.rs); one that did not would
        // only be missing here.
        if let Ok(desc) = TypeDesc::of(info) {
            types.push((desc.hash(), info, desc));
        }
    }

    /// The answer to one request: found by hash, as rcl's node type cache does.
    pub(crate) fn answer(&self, request: &GetTypeDescriptionRequest) -> GetTypeDescriptionResponse {
        let found = self.types.lock().ok().and_then(|types| {
            types
                .iter()
                .find(|(hash, _, _)| *hash == request.type_hash)
                .map(|(_, info, desc)| (*info, desc.clone()))
        });
        let Some((info, desc)) = found else {
            return GetTypeDescriptionResponse {
                successful: false,
                failure_reason: format!(
                    "type {} with hash {} is not used by this node",
                    request.type_name, request.type_hash
                ),
                ..Default::default()
            };
        };
        let type_sources = if request.include_type_sources {
            let mut sources = vec![source(info)];
            let mut queue: Vec<&TypeInfo> = info.deps.to_vec();
            while let Some(t) = queue.pop() {
                if !sources.iter().any(|s| s.type_name == t.full_name()) {
                    sources.push(source(t));
                    queue.extend(t.deps.iter().copied());
                }
            }
            sources[1..].sort_by(|a, b| a.type_name.cmp(&b.type_name));
            sources
        } else {
            Vec::new()
        };
        GetTypeDescriptionResponse {
            successful: true,
            failure_reason: String::new(),
            type_description: (&desc).into(),
            type_sources,
            extra_information: Vec::new(),
        }
    }
}

fn source(info: &TypeInfo) -> TypeSource {
    TypeSource {
        type_name: info.full_name(),
        encoding: "msg".to_owned(),
        raw_file_contents: info.definition.to_owned(),
    }
}

/// Answers requests until shutdown. A response that cannot be sent is logged and the
/// server goes on: it never waits on a client.
pub(crate) async fn serve(
    server: ServiceServer<GetTypeDescriptionRequest, GetTypeDescriptionResponse>,
    registry: Arc<TypeRegistry>,
    shutdown: Shutdown,
    logger: Logger,
) {
    let mut requests = Box::pin(server.requests());
    loop {
        futures::select! {
            r = requests.select_next_some() => match r {
                Ok(pending) => {
                    let response = registry.answer(&pending.request);
                    if let Err(e) = server.respond(pending, response) {
                        logger.warn(e);
                    }
                }
                Err(e) => logger.warn(e),
            },
            () = shutdown.wait().fuse() => return,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{Odometry, RosMsg, Twist};

    fn request(info: &TypeInfo, hash: String) -> GetTypeDescriptionRequest {
        GetTypeDescriptionRequest {
            type_name: info.full_name(),
            type_hash: hash,
            include_type_sources: true,
        }
    }

    #[test]
    fn a_registered_type_is_found_by_hash_with_its_sources() {
        let registry = TypeRegistry::default();
        registry.register(Twist::INFO);
        registry.register(Twist::INFO);
        let hash = TypeDesc::of(Twist::INFO).unwrap().hash();
        let r = registry.answer(&request(Twist::INFO, hash));
        assert!(r.successful, "{}", r.failure_reason);
        assert_eq!(
            r.type_description.type_description.type_name,
            "geometry_msgs/msg/Twist"
        );
        let sources: Vec<&str> = r
            .type_sources
            .iter()
            .map(|s| s.type_name.as_str())
            .collect();
        assert_eq!(
            sources,
            ["geometry_msgs/msg/Twist", "geometry_msgs/msg/Vector3"]
        );
        assert_eq!(
            r.type_sources[1].raw_file_contents,
            "float64 x\nfloat64 y\nfloat64 z\n"
        );
    }

    #[test]
    fn an_unused_type_or_a_wrong_hash_is_refused_with_the_reason() {
        let registry = TypeRegistry::default();
        registry.register(Twist::INFO);
        let odom_hash = TypeDesc::of(Odometry::INFO).unwrap().hash();
        let r = registry.answer(&request(Odometry::INFO, odom_hash));
        assert!(!r.successful);
        assert!(
            r.failure_reason.contains("is not used by this node"),
            "{}",
            r.failure_reason
        );
        let r = registry.answer(&request(Twist::INFO, "RIHS01_00".into()));
        assert!(!r.successful);
    }
}
