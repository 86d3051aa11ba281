//! What can go wrong opening and using colearn's iceoryx2 services, typed, so
//! that a caller can tell a service created with another configuration (a
//! process of another build or capacity still holds it) from no pipeline
//! being up, and both from a transport failure. iceoryx2's own errors are
//! kept as the sources.

use std::path::PathBuf;
use std::time::Duration;

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::port_factory::client::ClientCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::service::service_name::ServiceNameError;

/// The result of this crate's functions.
pub type Result<T> = std::result::Result<T, Error>;

/// An error of this crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A service name iceoryx2 does not accept (empty, too long).
    #[error("invalid service name {name:?}")]
    InvalidName {
        /// The name.
        name: String,
        /// Why iceoryx2 refused it.
        #[source]
        source: ServiceNameError,
    },

    /// A namespace that cannot prefix iceoryx2's file names (its domain):
    /// too long, or with a character a file name cannot hold.
    #[error(
        "invalid namespace {namespace:?}: it names an iceoryx2 domain, so it must be a file name"
    )]
    InvalidNamespace {
        /// The namespace.
        namespace: String,
        /// Why iceoryx2 refused it.
        #[source]
        source: iceoryx2::prelude::SemanticStringError,
    },

    /// The process's iceoryx2 node could not be created.
    #[error("cannot create an iceoryx2 node")]
    NodeCreation(#[source] NodeCreationFailure),

    /// The iceoryx2 nodes could not be listed (to clean up dead ones).
    #[error("cannot list iceoryx2 nodes")]
    NodeList(#[source] NodeListFailure),

    /// A service of this name exists but was created with another
    /// configuration than this process asks for: another payload or header
    /// type, messaging pattern, capacity, attributes or iceoryx2 version.
    /// Some process of another build (or an older run that is still up)
    /// holds it; this one cannot use it until that process stops.
    #[error(
        "the {service} service exists with another configuration (a process of another build or \
         capacity holds it; stop it, or use another namespace)"
    )]
    IncompatibleService {
        /// Which service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ServiceError,
    },

    /// A service could not be opened or created for a reason other than an
    /// incompatible configuration (permissions, a corrupted or hanging
    /// service, too many nodes, an interrupt).
    #[error("cannot open the {service} service")]
    Service {
        /// Which service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ServiceError,
    },

    /// No supervisor serves the namespace's control service: no pipeline
    /// is running there.
    #[error("no pipeline is running in namespace {namespace:?} (start one with `colearn run`)")]
    NotRunning {
        /// The namespace.
        namespace: String,
    },

    /// Another supervisor already serves the namespace's control service.
    #[error(
        "a pipeline is already running in namespace {namespace:?}; stop it or give this run \
         another --namespace"
    )]
    AlreadyRunning {
        /// The namespace.
        namespace: String,
    },

    /// The server (the supervisor) went away before it answered a request.
    #[error("the {server} went away before answering")]
    ServerGone {
        /// Which server.
        server: &'static str,
    },

    /// A port (publisher, subscriber, notifier, listener, client, server)
    /// could not be created.
    #[error("cannot create the {port}")]
    PortCreation {
        /// Which port.
        port: String,
        /// iceoryx2's reason.
        #[source]
        source: PortError,
    },

    /// No shared memory for a message (a sample or a request).
    #[error("cannot loan a message")]
    Loan(#[from] LoanError),

    /// A message could not be delivered.
    #[error("cannot send a message")]
    Send(#[from] SendError),

    /// A request could not be sent.
    #[error("cannot send a request")]
    RequestSend(#[from] RequestSendError),

    /// A message could not be received.
    #[error("cannot receive a message")]
    Receive(#[from] ReceiveError),

    /// A port could not connect to its counterparts (to receive, or to
    /// deliver its history to a late joiner).
    #[error("cannot connect to the other ports of a service")]
    Connection(#[from] ConnectionFailure),

    /// A wake-up event could not be sent.
    #[error("cannot send a wake-up event")]
    Notify(#[from] NotifierNotifyError),

    /// Waiting on a wake-up listener failed.
    #[error("cannot wait on a wake-up listener")]
    Wait(#[from] ListenerWaitError),

    /// A wait (for subscribers, for an answer) ran out of time.
    #[error("timed out after {timeout:?} waiting for {what}")]
    Timeout {
        /// What was waited for.
        what: String,
        /// How long.
        timeout: Duration,
    },

    /// The process was asked to stop (SIGTERM, SIGINT) while it waited.
    #[error("interrupted")]
    Interrupted,

    /// A message too large for its length field.
    #[error("a message of {len} bytes is too large")]
    TooLarge {
        /// Its length.
        len: usize,
    },

    /// A file could not be written.
    #[error("cannot write {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

impl Error {
    /// Whether a service exists with another configuration
    /// ([`Error::IncompatibleService`]).
    pub fn is_incompatible_service(&self) -> bool {
        matches!(self, Error::IncompatibleService { .. })
    }

    /// Whether no pipeline is running ([`Error::NotRunning`]).
    pub fn is_not_running(&self) -> bool {
        matches!(self, Error::NotRunning { .. })
    }

    /// The error of opening (or creating) `service`: an
    /// [`Error::IncompatibleService`] if its configuration is not ours,
    /// [`Error::Service`] otherwise.
    pub(crate) fn service(service: impl Into<String>, source: impl Into<ServiceError>) -> Self {
        let source = source.into();
        let service = service.into();
        if source.is_incompatible() {
            Error::IncompatibleService { service, source }
        } else {
            Error::Service { service, source }
        }
    }

    /// A function making the error of creating `port`, for `map_err`.
    pub(crate) fn port<E: Into<PortError>>(port: impl Into<String>) -> impl FnOnce(E) -> Self {
        move |e| Error::PortCreation {
            port: port.into(),
            source: e.into(),
        }
    }
}

/// iceoryx2's reason a service could not be opened or created, per
/// messaging pattern.
#[derive(Debug, Clone, Copy, thiserror::Error)]
#[non_exhaustive]
pub enum ServiceError {
    /// A publish-subscribe service.
    #[error(transparent)]
    PublishSubscribe(#[from] PublishSubscribeOpenOrCreateError),
    /// An event service.
    #[error(transparent)]
    Event(#[from] EventOpenOrCreateError),
    /// A request-response service.
    #[error(transparent)]
    RequestResponse(#[from] RequestResponseOpenOrCreateError),
}

impl ServiceError {
    /// Whether the service exists with a configuration other than the one
    /// asked for (types, pattern, attributes, capacities, version).
    pub fn is_incompatible(&self) -> bool {
        use EventOpenError as E;
        use PublishSubscribeOpenError as P;
        use RequestResponseOpenError as R;
        match self {
            ServiceError::PublishSubscribe(
                PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(e),
            ) => matches!(
                e,
                P::IncompatibleTypes
                    | P::IncompatibleMessagingPattern
                    | P::IncompatibleAttributes
                    | P::IncompatibleOverflowBehavior
                    | P::DoesNotSupportRequestedMinBufferSize
                    | P::DoesNotSupportRequestedMinHistorySize
                    | P::DoesNotSupportRequestedMinSubscriberBorrowedSamples
                    | P::DoesNotSupportRequestedAmountOfPublishers
                    | P::DoesNotSupportRequestedAmountOfSubscribers
                    | P::DoesNotSupportRequestedAmountOfNodes
                    | P::VersionMismatch
            ),
            ServiceError::Event(EventOpenOrCreateError::EventOpenError(e)) => matches!(
                e,
                E::IncompatibleMessagingPattern
                    | E::IncompatibleAttributes
                    | E::IncompatibleDeadline
                    | E::IncompatibleNotifierCreatedEvent
                    | E::IncompatibleNotifierDroppedEvent
                    | E::IncompatibleNotifierDeadEvent
                    | E::DoesNotSupportRequestedAmountOfNotifiers
                    | E::DoesNotSupportRequestedAmountOfListeners
                    | E::DoesNotSupportRequestedMaxEventId
                    | E::DoesNotSupportRequestedAmountOfNodes
                    | E::VersionMismatch
            ),
            ServiceError::RequestResponse(
                RequestResponseOpenOrCreateError::RequestResponseOpenError(e),
            ) => matches!(
                e,
                R::IncompatibleRequestOrResponseType
                    | R::IncompatibleMessagingPattern
                    | R::IncompatibleAttributes
                    | R::IncompatibleOverflowBehaviorForRequests
                    | R::IncompatibleOverflowBehaviorForResponses
                    | R::IncompatibleBehaviorForFireAndForgetRequests
                    | R::DoesNotSupportRequestedAmountOfClientRequestLoans
                    | R::DoesNotSupportRequestedAmountOfActiveRequestsPerClient
                    | R::DoesNotSupportRequestedResponseBufferSize
                    | R::DoesNotSupportRequestedAmountOfServers
                    | R::DoesNotSupportRequestedAmountOfClients
                    | R::DoesNotSupportRequestedAmountOfNodes
                    | R::DoesNotSupportRequestedAmountOfBorrowedResponsesPerPendingResponse
                    | R::VersionMismatch
            ),
            _ => false,
        }
    }
}

/// iceoryx2's reason a port could not be created, per kind of port.
#[derive(Debug, Clone, Copy, thiserror::Error)]
#[non_exhaustive]
pub enum PortError {
    /// A publisher.
    #[error(transparent)]
    Publisher(#[from] PublisherCreateError),
    /// A subscriber.
    #[error(transparent)]
    Subscriber(#[from] SubscriberCreateError),
    /// A notifier.
    #[error(transparent)]
    Notifier(#[from] NotifierCreateError),
    /// A listener.
    #[error(transparent)]
    Listener(#[from] ListenerCreateError),
    /// A request-response client.
    #[error(transparent)]
    Client(#[from] ClientCreateError),
    /// A request-response server.
    #[error(transparent)]
    Server(#[from] ServerCreateError),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incompatible_configurations_are_told_from_other_failures() {
        let wrong_type = Error::service(
            "state",
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::IncompatibleTypes,
            ),
        );
        assert!(wrong_type.is_incompatible_service(), "{wrong_type:?}");
        let no_permission = Error::service(
            "state",
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::InsufficientPermissions,
            ),
        );
        assert!(matches!(no_permission, Error::Service { .. }));
        let in_flux = Error::service("control", RequestResponseOpenOrCreateError::SystemInFlux);
        assert!(matches!(in_flux, Error::Service { .. }));
    }

    /// Names no other test or run uses.
    fn names(test: &str) -> ipc_types::ServiceNames {
        ipc_types::ServiceNames::new(
            &format!("colearn-test-ipc-ports-{test}-{}", std::process::id()),
            1,
        )
    }

    #[test]
    fn a_table_service_created_with_other_capacities_is_incompatible() {
        use iceoryx2::prelude::*;
        use ipc_types::{GaitPrediction, PredictionTableHeader, Topic};

        let names = names("incompatible");
        // Another build's table service: fewer subscribers than ours admits.
        let other = NodeBuilder::new()
            .config(&crate::domain_config(names.namespace()).unwrap())
            .create::<crate::Service>()
            .unwrap();
        let name = ServiceName::new(&names.topic(Topic::PredictionTable)).unwrap();
        let _theirs = other
            .service_builder(&name)
            .publish_subscribe::<[GaitPrediction]>()
            .user_header::<PredictionTableHeader>()
            .max_subscribers(1)
            .create()
            .unwrap();
        let ports = crate::Ports::new(names).unwrap();
        let e = ports.table_subscriber().unwrap_err();
        assert!(e.is_incompatible_service(), "{e:?}");
        assert!(e.to_string().contains("another configuration"), "{e}");
        // So is a service of another payload type.
        let _ours = ports.subscriber::<u64>(Topic::RobotState).unwrap();
        let e = ports.subscriber::<u32>(Topic::RobotState).unwrap_err();
        assert!(e.is_incompatible_service(), "{e:?}");
    }

    #[test]
    fn a_table_service_of_an_older_build_is_refused_not_misread() {
        use iceoryx2::prelude::*;
        use ipc_types::{GaitPrediction, MessageHeader, Topic};

        /// Version 2 of the table's header, as a planner built before the
        /// variances' kind joined it declares it.
        #[derive(Clone, Copy, Debug, Default, ZeroCopySend)]
        #[repr(C)]
        #[type_name("colearn.PredictionTableHeader.v2")]
        struct PredictionTableHeaderV2 {
            header: MessageHeader,
            gait_count: u32,
            mixture_weight_count: u32,
            system_version: u64,
        }

        let ours = names("older-build");
        let ports = crate::Ports::new(ours.clone()).unwrap();
        let _ours = ports.table_publisher(3).unwrap();
        let other = NodeBuilder::new()
            .config(&crate::domain_config(ours.namespace()).unwrap())
            .create::<crate::Service>()
            .unwrap();
        let name = ServiceName::new(&ours.topic(Topic::PredictionTable)).unwrap();
        let theirs = other
            .service_builder(&name)
            .publish_subscribe::<[GaitPrediction]>()
            .user_header::<PredictionTableHeaderV2>()
            .open();
        assert!(
            matches!(theirs, Err(PublishSubscribeOpenError::IncompatibleTypes)),
            "{theirs:?}"
        );
        // And the other way round: our subscriber to an older learner's
        // table names the mismatch.
        let older = names("older-learner");
        let _old_learner = NodeBuilder::new()
            .config(&crate::domain_config(older.namespace()).unwrap())
            .create::<crate::Service>()
            .unwrap()
            .service_builder(&ServiceName::new(&older.topic(Topic::PredictionTable)).unwrap())
            .publish_subscribe::<[GaitPrediction]>()
            .user_header::<PredictionTableHeaderV2>()
            .create()
            .unwrap();
        let e = crate::Ports::new(older)
            .unwrap()
            .table_subscriber()
            .unwrap_err();
        assert!(e.is_incompatible_service(), "{e:?}");
        assert!(e.to_string().contains("another configuration"), "{e}");
    }

    #[test]
    fn a_namespace_is_a_domain_that_does_not_see_another_namespaces_services() {
        use iceoryx2::prelude::*;
        use ipc_types::Topic;

        let ours = names("domain-ours");
        let theirs = names("domain-theirs");
        let ports = crate::Ports::new(ours.clone()).unwrap();
        let _publisher = ports.publisher::<u64>(Topic::RobotState).unwrap();
        // The same service name, looked up from the other domain: absent.
        let other = NodeBuilder::new()
            .config(&crate::domain_config(theirs.namespace()).unwrap())
            .create::<crate::Service>()
            .unwrap();
        let name = ServiceName::new(&ours.topic(Topic::RobotState)).unwrap();
        let found = other
            .service_builder(&name)
            .publish_subscribe::<u64>()
            .open();
        assert!(
            matches!(found, Err(PublishSubscribeOpenError::DoesNotExist)),
            "{found:?}"
        );
        // From its own domain it is there.
        let same = NodeBuilder::new()
            .config(&crate::domain_config(ours.namespace()).unwrap())
            .create::<crate::Service>()
            .unwrap();
        assert!(
            same.service_builder(&name)
                .publish_subscribe::<u64>()
                .open()
                .is_ok()
        );
        // Any namespace makes a short prefix: a long one too.
        let long = "n".repeat(200);
        assert_eq!(crate::domain_prefix(&long).len(), 19);
        assert_ne!(crate::domain_prefix("a"), crate::domain_prefix("b"));
        assert!(crate::domain_config(&long).is_ok());
    }

    #[test]
    fn a_swap_without_a_running_pipeline_says_so() {
        let ports = crate::Ports::new(names("no-pipeline")).unwrap();
        let e = crate::control::request_swap(
            &ports,
            ipc_types::ProcessRole::Planner,
            Duration::from_secs(1),
        )
        .unwrap_err();
        assert!(e.is_not_running(), "{e:?}");
        assert!(e.to_string().contains("no pipeline is running"), "{e}");
    }

    #[test]
    fn the_error_is_a_std_error_that_keeps_iceoryx2s_reason() {
        fn assert_std<E: std::error::Error + Send + Sync + 'static>() {}
        assert_std::<Error>();
        let e = Error::port("publisher of the state service")(
            PublisherCreateError::ExceedsMaxSupportedPublishers,
        );
        let source = std::error::Error::source(&e).expect("a source").to_string();
        assert!(source.contains("ExceedsMaxSupportedPublishers"), "{source}");
        assert_eq!(
            e.to_string(),
            "cannot create the publisher of the state service"
        );
    }
}
