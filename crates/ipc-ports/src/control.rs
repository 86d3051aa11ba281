//! Swap requests to a running supervisor: `colearn swap ROLE` is the client,
//! the `colearn run` that owns the pipeline is the one server of its
//! namespace. The supervisor answers a request when the swap is over, so the
//! client's answer says how it went.

use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::PortFactory as _;
use ipc_types::{MessageHeader, ProcessRole, SwapReply, SwapRequest};

use crate::{Ports, Service, service_name};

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
        .context("cannot open the supervisor's control service")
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
    /// The control server of `ports`' namespace. Fails if another supervisor
    /// already serves it: two pipelines in one namespace would share
    /// services.
    pub fn new(ports: &Ports) -> Result<Self> {
        let service = swap_service(ports)?;
        if service.dynamic_config().number_of_servers() > 0 {
            bail!(
                "a pipeline is already running in namespace {:?}; stop it or give this run another --namespace",
                ports.names().namespace()
            );
        }
        let server = service
            .server_builder()
            .create()
            .context("cannot create the supervisor's control server")?;
        Ok(Self { server })
    }

    /// The next swap request, if one is waiting.
    pub fn receive(&self) -> Result<Option<PendingSwap>> {
        Ok(self.server.receive()?)
    }
}

/// Asks the supervisor of `ports`' namespace to swap `role`, and waits for
/// its answer for at most `timeout`.
pub fn request_swap(ports: &Ports, role: ProcessRole, timeout: Duration) -> Result<SwapReply> {
    let service = swap_service(ports)?;
    if service.dynamic_config().number_of_servers() == 0 {
        bail!(
            "no pipeline is running in namespace {:?} (start one with `colearn run`)",
            ports.names().namespace()
        );
    }
    let client: Client<Service, SwapRequest, (), SwapReply, ()> = service
        .client_builder()
        .create()
        .context("cannot create a control client")?;
    let pending = client
        .send_copy(SwapRequest {
            header: MessageHeader::new(ports.names().robot_id(), 0, 0, 0),
            role: role as u32,
            reserved: 0,
        })
        .context("cannot send the swap request")?;
    let start = Instant::now();
    loop {
        if let Some(reply) = pending.receive()? {
            return Ok(*reply.payload());
        }
        if start.elapsed() > Duration::from_millis(100)
            && !pending.is_connected()
            && !pending.has_response()
        {
            bail!("the supervisor went away before answering");
        }
        if start.elapsed() > timeout {
            bail!("no answer from the supervisor in {timeout:?}");
        }
        if ports.stop_requested() {
            bail!("interrupted");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
