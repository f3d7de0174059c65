//! Service responses that reach clients created just before their request.
//!
//! A ROS 2 client on rmw_fastrtps sees the service as available once *it* has matched the
//! server's request reader and response writer, and sends its request at once. The server side
//! may not have discovered the client's response reader yet: a response written then goes to
//! nobody (volatile durability) and the client waits forever. rmw_fastrtps's own servers guard
//! against this by waiting for the client's response reader before responding
//! (`rmw_send_response`, `check_for_subscription`); ros2-client does not. [`Responder`] does
//! the same for our servers: rmw_fastrtps puts the client's response reader GUID in the request's
//! related sample identity (Enhanced mapping), which ros2-client hands over as the request id's
//! `writer_gid`; the response waits until the participant has discovered that reader.

use std::time::{Duration, Instant};

use ros2_client::RmwRequestId;
use rustdds::{DomainParticipant, GUID};
use tracing::{debug, warn};

/// Longest wait for a requesting client's response reader: 2 s. Discovery on loopback takes up
/// to a few hundred ms on a loaded machine; rmw_fastrtps waits 100 ms and then sends anyway,
/// which loses the response in exactly the case this guards against, so we wait longer (a
/// service call is a human's or a script's action, a 2 s worst case is acceptable) and then send
/// anyway too.
pub const CLIENT_READER_WAIT: Duration = Duration::from_secs(2);

/// Extra time after the reader shows up in the discovery database, for the participant's event
/// loop to add it to the response writer (the two happen on different threads): 20 ms.
const MATCH_GRACE: Duration = Duration::from_millis(20);

/// Sends service responses once the requesting client can receive them.
#[derive(Clone)]
pub struct Responder {
    participant: DomainParticipant,
    wait: Duration,
}

impl Responder {
    /// A responder on the node's participant, waiting up to [`CLIENT_READER_WAIT`].
    pub fn new(participant: DomainParticipant) -> Self {
        Responder {
            participant,
            wait: CLIENT_READER_WAIT,
        }
    }

    /// This responder, waiting up to `wait` for the client's reader instead.
    pub fn wait_at_most(self, wait: Duration) -> Self {
        Responder { wait, ..self }
    }

    /// The client's response reader named by the request id, when the id names a reader (a
    /// Fast DDS client); other clients (ros2-client's, Cyclone's) name their request writer.
    pub fn client_reader(id: &RmwRequestId) -> Option<GUID> {
        let guid = GUID::from(id.writer_gid);
        guid.entity_id.kind().is_reader().then_some(guid)
    }

    fn discovered(&self, guid: GUID) -> bool {
        self.participant
            .discovered_readers()
            .iter()
            .any(|r| r.reader_proxy.remote_reader_guid == guid)
    }

    /// Waits until the client that sent request `id` can receive the response (returns at once
    /// when the id names no reader); returns false when it gave up after the wait.
    pub async fn ready(&self, id: &RmwRequestId) -> bool {
        let Some(reader) = Self::client_reader(id) else {
            return true;
        };
        if self.discovered(reader) {
            return true;
        }
        let start = Instant::now();
        while start.elapsed() < self.wait {
            tokio::time::sleep(Duration::from_millis(5)).await;
            if self.discovered(reader) {
                debug!(
                    "service client reader {reader:?} discovered after {:.0} ms",
                    start.elapsed().as_secs_f64() * 1e3
                );
                tokio::time::sleep(MATCH_GRACE).await;
                return true;
            }
        }
        warn!(
            "the service client's response reader {reader:?} was not discovered within {:.1} s; responding anyway",
            self.wait.as_secs_f64()
        );
        false
    }

    /// Sends `response` to request `id` on `server` once the client can receive it.
    pub async fn respond<Req, Resp>(
        &self,
        server: &ros2_client::Server<Req, Resp>,
        id: RmwRequestId,
        response: Resp,
    ) -> Result<(), String>
    where
        Req: ros2_client::Message + 'static,
        Resp: ros2_client::Message + 'static,
    {
        self.ready(&id).await;
        server
            .async_send_response(id, response)
            .await
            .map_err(|e| format!("{e:?}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::args::RosArgs;
    use crate::node::{NodeSpec, RosNode};

    fn request_from(guid: GUID) -> RmwRequestId {
        RmwRequestId {
            writer_gid: guid.into(),
            sequence_number: 1,
        }
    }

    /// Real participants on a domain of their own: the server's responder waits for a reader
    /// of another participant, passes at once for ids naming a writer, and gives up on a
    /// reader nobody has.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn waits_for_the_named_reader_only() -> anyhow::Result<()> {
        let domain = crate::testing::claim_domain();
        let node = |name: &str| {
            RosNode::with_domain(NodeSpec::new(name, "/"), &RosArgs::default(), domain)
        };
        let server = node("responder_test_server")?;
        let responder = server.responder();
        let client = node("responder_test_client")?;
        let reader = client.raw_subscription(
            "/responder_test",
            "std_msgs/msg/String",
            &crate::qos::default_profile(),
        )?;
        let id = request_from(reader.guid());
        assert_eq!(Responder::client_reader(&id), Some(reader.guid()));
        let t = Instant::now();
        assert!(
            responder.ready(&id).await,
            "the client's reader was never discovered"
        );
        println!(
            "reader of another participant discovered after {:.0} ms",
            t.elapsed().as_secs_f64() * 1e3
        );
        // Discovered now: no wait at all.
        let t = Instant::now();
        assert!(responder.ready(&id).await);
        assert!(t.elapsed() < Duration::from_millis(50), "{:?}", t.elapsed());

        // A writer's GUID (a ros2-client or Cyclone client): no reader to wait for.
        let writer = client.raw_publisher(
            "/responder_test",
            "std_msgs/msg/String",
            &crate::qos::default_profile(),
        )?;
        let wid = request_from(writer.guid());
        assert_eq!(Responder::client_reader(&wid), None);
        let t = Instant::now();
        assert!(responder.ready(&wid).await);
        assert!(t.elapsed() < Duration::from_millis(50));

        // A reader that does not exist: waits the whole (here short) time, then gives up.
        let mut ghost = reader.guid();
        ghost.entity_id.entity_key[0] ^= 0x5a;
        let short = server.responder().wait_at_most(Duration::from_millis(300));
        let t = Instant::now();
        assert!(!short.ready(&request_from(ghost)).await);
        assert!(t.elapsed() >= Duration::from_millis(300));
        Ok(())
    }
}
