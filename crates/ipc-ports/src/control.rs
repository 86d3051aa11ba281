//! Swap requests to a running supervisor: `colearn swap ROLE` is the client,
//! the `colearn run` that owns the pipeline is the one server of its
//! namespace. The supervisor answers a request when the swap is over, so the
//! client's answer says how it went.

use std::time::{Duration, Instant};

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::PortFactory as _;
use iceoryx2::service::port_factory::server::ServerCreateError;
use ipc_types::{MessageHeader, ProcessRole, SwapReply, SwapRequest};

use crate::{Error, Ports, Result, Service, service_name};

/// The control service's name in errors.
const CONTROL: &str = "supervisor's control";

type SwapService = iceoryx2::service::port_factory::request_response::PortFactory<
    Service,
    SwapRequest,
    (),
    SwapReply,
    (),
>;
/// A swap request the supervisor holds until the swap is over; answer it
/// with `send_copy`.
pub type PendingSwap = ActiveRequest<Service, SwapRequest, (), SwapReply, ()>;

fn swap_service(ports: &Ports) -> Result<SwapService> {
    let name = service_name(&ports.names().supervisor_control())?;
    ports
        .node()
        .service_builder(&name)
        .request_response::<SwapRequest, SwapReply>()
        .max_servers(1)
        .open_or_create()
        .map_err(|e| Error::service(CONTROL, e))
}

/// The supervisor's side.
pub struct SwapServer {
    server: Server<Service, SwapRequest, (), SwapReply, ()>,
}

impl std::fmt::Debug for SwapServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SwapServer").finish_non_exhaustive()
    }
}

impl SwapServer {
    /// The control server of `ports`' namespace. Fails with
    /// [`Error::AlreadyRunning`] if another supervisor already serves it:
    /// two pipelines in one namespace would share services.
    pub fn new(ports: &Ports) -> Result<Self> {
        let already_running = || Error::AlreadyRunning {
            namespace: ports.names().namespace().to_owned(),
        };
        let service = swap_service(ports)?;
        if service.dynamic_config().number_of_servers() > 0 {
            return Err(already_running());
        }
        let server = match service.server_builder().create() {
            Ok(server) => server,
            // Another supervisor took the one server slot since the check.
            Err(ServerCreateError::ExceedsMaxSupportedServers) => return Err(already_running()),
            Err(e) => return Err(Error::port("supervisor's control server")(e)),
        };
        Ok(Self { server })
    }

    /// The next swap request, if one is waiting.
    pub fn receive(&self) -> Result<Option<PendingSwap>> {
        Ok(self.server.receive()?)
    }
}

/// Asks the supervisor of `ports`' namespace to swap `role`, and waits for
/// its answer for at most `timeout`. Fails with [`Error::NotRunning`] if no
/// supervisor serves the namespace, [`Error::ServerGone`] if it went away
/// before answering, [`Error::Timeout`] if it did not answer in time.
pub fn request_swap(ports: &Ports, role: ProcessRole, timeout: Duration) -> Result<SwapReply> {
    let service = swap_service(ports)?;
    if service.dynamic_config().number_of_servers() == 0 {
        return Err(Error::NotRunning {
            namespace: ports.names().namespace().to_owned(),
        });
    }
    let client: Client<Service, SwapRequest, (), SwapReply, ()> = service
        .client_builder()
        .create()
        .map_err(Error::port("control client"))?;
    let pending = client.send_copy(SwapRequest {
        header: MessageHeader::new(ports.names().robot_id(), 0, 0, 0),
        role: role as u32,
        reserved: 0,
    })?;
    let start = Instant::now();
    loop {
        if let Some(reply) = pending.receive()? {
            return Ok(*reply.payload());
        }
        if start.elapsed() > Duration::from_millis(100)
            && !pending.is_connected()
            && !pending.has_response()
        {
            return Err(Error::ServerGone {
                server: "supervisor",
            });
        }
        if start.elapsed() > timeout {
            return Err(Error::Timeout {
                what: "the supervisor's answer".to_owned(),
                timeout,
            });
        }
        if ports.stop_requested() {
            return Err(Error::Interrupted);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
