//! Transports: the same publish-subscribe interface over iceoryx2 shared memory
//! (stages in separate processes) and in process (one process, tests).
//!
//! Receiving never blocks: a subscriber hands back what has arrived, oldest first,
//! or the newest only ([`Subscribe::latest`]), so a time-triggered 1 kHz stage reads
//! its inputs at the start of a tick without waiting for anyone.
//!
//! Publishing loans a sample ([`Publish::loan`]), writes it in place and sends it
//! ([`Publish::send`]); over iceoryx2 the sample is written in shared memory and
//! sending passes only its offset.
//!
//! Each message type has one service, `<instance>/motioncue/<Topic>`; the instance
//! name keeps two motioncue servers on one machine apart.

use std::any::Any;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};
use std::sync::{Arc, Mutex};

use iceoryx2::prelude::ZeroCopySend;

use crate::{
    ActuatorCommand, AircraftMotion, InputStatus, LegFeedback, MpcGainsChange, OperatorHoldState,
    PlatformReference, Telemetry, WashoutGainsChange,
};

/// Samples a subscriber keeps before the oldest are overwritten.
pub const SUBSCRIBER_BUFFER: usize = 64;

/// A transport failure, naming the topic and what failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TransportError {
    #[error("transport `{topic}`: {operation} failed: {reason}")]
    Port {
        topic: &'static str,
        operation: &'static str,
        reason: String,
    },
    #[error("instance name `{0}` is not usable: expected 1 to 64 of [A-Za-z0-9_-]")]
    InstanceName(String),
    /// The directory for iceoryx2's files is missing, shared or someone else's.
    #[error("iceoryx2 directory {path}: {reason}")]
    Directory { path: String, reason: String },
    /// Another process already publishes this topic on the instance: each topic
    /// has one publisher, so nothing else can command the platform.
    #[error(
        "transport `{topic}` of instance `{instance}` already has its one publisher: \
         another stage or process publishes it"
    )]
    PublisherTaken {
        topic: &'static str,
        instance: String,
    },
}

/// A pipeline message with its service topic.
pub trait Message: Copy + Default + Send + std::fmt::Debug + ZeroCopySend + 'static {
    /// The service's last name component.
    const TOPIC: &'static str;
}

impl Message for AircraftMotion {
    const TOPIC: &'static str = "AircraftMotion";
}
impl Message for PlatformReference {
    const TOPIC: &'static str = "PlatformReference";
}
impl Message for ActuatorCommand {
    const TOPIC: &'static str = "ActuatorCommand";
}
impl Message for LegFeedback {
    const TOPIC: &'static str = "LegFeedback";
}
impl Message for Telemetry {
    const TOPIC: &'static str = "Telemetry";
}
impl Message for InputStatus {
    const TOPIC: &'static str = "InputStatus";
}
impl Message for WashoutGainsChange {
    const TOPIC: &'static str = "WashoutGains";
}
impl Message for MpcGainsChange {
    const TOPIC: &'static str = "MpcGains";
}
impl Message for OperatorHoldState {
    const TOPIC: &'static str = "OperatorHold";
}

pub trait Publish<M: Message> {
    /// A sample loaned from the transport, written in place, then sent with [`Publish::send`].
    /// Dropping it unsent discards it.
    type Loan: std::ops::DerefMut<Target = M>;

    /// Loans a sample initialised to `M::default()`.
    fn loan(&mut self) -> Result<Self::Loan, TransportError>;

    /// Sends a loaned sample.
    fn send(&mut self, loan: Self::Loan) -> Result<(), TransportError>;

    /// Loans, copies `message` in and sends: for callers that already hold a message.
    fn publish(&mut self, message: &M) -> Result<(), TransportError> {
        let mut loan = self.loan()?;
        *loan = *message;
        self.send(loan)
    }
}

pub trait Subscribe<M: Message> {
    /// The oldest message not yet received, if any. Never blocks.
    fn receive(&mut self) -> Result<Option<M>, TransportError>;

    /// Everything that has arrived, keeping only the newest. Never blocks.
    fn latest(&mut self) -> Result<Option<M>, TransportError> {
        let mut newest = None;
        while let Some(message) = self.receive()? {
            newest = Some(message);
        }
        Ok(newest)
    }
}

/// Makes publishers and subscribers for any [`Message`].
pub trait Transport {
    type Publisher<M: Message>: Publish<M>;
    type Subscriber<M: Message>: Subscribe<M>;
    fn publisher<M: Message>(&self) -> Result<Self::Publisher<M>, TransportError>;
    fn subscriber<M: Message>(&self) -> Result<Self::Subscriber<M>, TransportError>;
}

/// Where this user's iceoryx2 files live: `$XDG_RUNTIME_DIR/motioncue-iceoryx2`,
/// or `/tmp/motioncue-iceoryx2-<uid>` without one. Created owner-only; refused
/// when it is a symlink, someone else's, or open to group or others, so another
/// local user can neither read nor squat on a server's files.
pub fn private_directory() -> Result<std::path::PathBuf, TransportError> {
    // SAFETY: geteuid has no preconditions.
    let uid = unsafe { libc::geteuid() };
    let path = match std::env::var_os("XDG_RUNTIME_DIR").filter(|dir| !dir.is_empty()) {
        Some(runtime) => std::path::Path::new(&runtime).join("motioncue-iceoryx2"),
        None => std::path::PathBuf::from(format!("/tmp/motioncue-iceoryx2-{uid}")),
    };
    ensure_private_directory(&path)?;
    Ok(path)
}

/// Creates `path` owner-only if it is missing; checks that it is a directory of
/// this user that nobody else can use.
pub fn ensure_private_directory(path: &std::path::Path) -> Result<(), TransportError> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    // SAFETY: geteuid has no preconditions.
    let uid = unsafe { libc::geteuid() };
    let refuse = |reason: String| TransportError::Directory {
        path: path.display().to_string(),
        reason,
    };
    match std::fs::DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {}
        Err(error) if error.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(error) => return Err(refuse(format!("cannot create it: {error}"))),
    }
    let metadata = std::fs::symlink_metadata(path)
        .map_err(|error| refuse(format!("cannot read it: {error}")))?;
    if !metadata.is_dir() {
        return Err(refuse("is not a directory (a symlink or a file)".into()));
    }
    if metadata.uid() != uid {
        return Err(refuse(format!(
            "belongs to user {}, not to this user ({uid})",
            metadata.uid()
        )));
    }
    if metadata.mode() & 0o077 != 0 {
        return Err(refuse(format!(
            "has mode {:o}: expected access for its owner only (700)",
            metadata.mode() & 0o777
        )));
    }
    Ok(())
}

/// iceoryx2's settings for every node of this user: files in
/// [`private_directory`], shared memory named per user.
fn iceoryx_config() -> Result<&'static iceoryx2::config::Config, TransportError> {
    static CONFIG: std::sync::OnceLock<Result<iceoryx2::config::Config, TransportError>> =
        std::sync::OnceLock::new();
    CONFIG
        .get_or_init(|| {
            use iceoryx2::prelude::SemanticString;
            let directory = private_directory()?;
            let text = format!("{}/", directory.display());
            let unusable = |reason: String| TransportError::Directory {
                path: text.clone(),
                reason,
            };
            let root = iceoryx2_bb_system_types::path::Path::new(text.as_bytes())
                .map_err(|error| unusable(format!("not usable by iceoryx2: {error:?}")))?;
            // SAFETY: geteuid has no preconditions.
            let prefix = format!("mc{}_", unsafe { libc::geteuid() });
            let prefix = iceoryx2_bb_system_types::file_name::FileName::new(prefix.as_bytes())
                .map_err(|error| unusable(format!("prefix not usable: {error:?}")))?;
            let mut config = iceoryx2::config::Config::default();
            config.global.set_root_path(&root);
            config.global.prefix = prefix;
            Ok(config)
        })
        .as_ref()
        .map_err(Clone::clone)
}

fn check_instance(instance: &str) -> Result<(), TransportError> {
    let valid = !instance.is_empty()
        && instance.len() <= 64
        && instance
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if valid {
        Ok(())
    } else {
        Err(TransportError::InstanceName(instance.to_string()))
    }
}

fn port_error(
    topic: &'static str,
    operation: &'static str,
    error: impl std::fmt::Debug,
) -> TransportError {
    TransportError::Port {
        topic,
        operation,
        reason: format!("{error:?}"),
    }
}

// ---------------------------------------------------------------------------
// iceoryx2

/// iceoryx2 publish-subscribe, one node per transport (ports are not `Send`).
pub struct Iceoryx {
    node: iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
    instance: String,
}

impl Iceoryx {
    /// A node for the motioncue server called `instance`.
    pub fn new(instance: &str) -> Result<Self, TransportError> {
        Self::for_stage(instance, "client")
    }

    /// A node named `<instance>/<stage>`, so peers can watch whether it lives
    /// ([`Iceoryx::peers`]).
    pub fn for_stage(instance: &str, stage: &str) -> Result<Self, TransportError> {
        check_instance(instance)?;
        check_instance(stage)?;
        iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
        let name = iceoryx2::prelude::NodeName::new(&format!("{instance}/{stage}"))
            .map_err(|e| port_error("node", "name node", e))?;
        let node = iceoryx2::prelude::NodeBuilder::new()
            .name(&name)
            .config(iceoryx_config()?)
            .create::<iceoryx2::service::ipc::Service>()
            .map_err(|e| port_error("node", "create node", e))?;
        Ok(Self {
            node,
            instance: instance.to_string(),
        })
    }

    /// The stages of this instance that are alive, and those that died without
    /// cleaning up (a SIGKILL, a crash). Dead stages' shared-memory resources are
    /// removed as they are found, so the next start of that stage works.
    pub fn peers(&self) -> Result<Peers, TransportError> {
        use iceoryx2::node::{NodeState, NodeView};
        let prefix = format!("{}/", self.instance);
        let stage_of = |details: &Option<iceoryx2::node::NodeDetails>| {
            details
                .as_ref()
                .and_then(|details| details.name().as_str().strip_prefix(&prefix))
                .map(str::to_string)
        };
        let mut peers = Peers::default();
        iceoryx2::node::Node::<iceoryx2::service::ipc::Service>::list(
            self.node.config(),
            |state| {
                match state {
                    NodeState::Alive(view) => peers.alive.extend(stage_of(view.details())),
                    NodeState::Dead(view) => {
                        if let Some(stage) = stage_of(view.details()) {
                            peers.dead.push(stage);
                            // Another peer may be cleaning it at the same moment; either
                            // way it is gone on the next listing.
                            let _ = view.try_remove_stale_resources();
                        }
                    }
                    NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
                }
                iceoryx2::prelude::CallbackProgression::Continue
            },
        )
        .map_err(|e| port_error("node", "list nodes", e))?;
        Ok(peers)
    }

    fn service<M: Message>(
        &self,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<
            iceoryx2::service::ipc::Service,
            M,
            (),
        >,
        TransportError,
    > {
        let name = format!("{}/motioncue/{}", self.instance, M::TOPIC);
        let name = name
            .as_str()
            .try_into()
            .map_err(|e| port_error(M::TOPIC, "name service", e))?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<M>()
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .history_size(0)
            .enable_safe_overflow(true)
            // One publisher per topic: only the stage that owns a topic can publish it.
            .max_publishers(1)
            .max_subscribers(8)
            .open_or_create()
            .map_err(|e| port_error(M::TOPIC, "open or create service", e))
    }
}

/// The stages of one instance by state, as [`Iceoryx::peers`] found them.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Peers {
    pub alive: Vec<String>,
    /// Died without cleaning up; their resources have just been removed.
    pub dead: Vec<String>,
}

/// A live process of a motioncue instance: its node's name after the instance
/// (`serve`, a stage) and its process id.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InstanceProcess {
    pub role: String,
    pub pid: u32,
}

/// The live processes of `instance`, from the nodes in this user's private
/// iceoryx2 directory, without creating a node.
pub fn instance_processes(instance: &str) -> Result<Vec<InstanceProcess>, TransportError> {
    use iceoryx2::node::{NodeState, NodeView};
    check_instance(instance)?;
    let prefix = format!("{instance}/");
    let mut processes = Vec::new();
    iceoryx2::node::Node::<iceoryx2::service::ipc::Service>::list(iceoryx_config()?, |state| {
        if let NodeState::Alive(view) = state {
            let role = view
                .details()
                .as_ref()
                .and_then(|details| details.name().as_str().strip_prefix(&prefix))
                .map(str::to_string);
            let pid = view
                .id()
                .pid::<iceoryx2::service::ipc::Service>()
                .ok()
                .and_then(|pid| u32::try_from(pid.value()).ok());
            if let (Some(role), Some(pid)) = (role, pid) {
                processes.push(InstanceProcess { role, pid });
            }
        }
        iceoryx2::prelude::CallbackProgression::Continue
    })
    .map_err(|e| port_error("node", "list nodes", e))?;
    Ok(processes)
}

pub struct IceoryxPublisher<M: Message> {
    port: iceoryx2::port::publisher::Publisher<iceoryx2::service::ipc::Service, M, ()>,
}

/// A sample in iceoryx2 shared memory, loaned by an [`IceoryxPublisher`] and sent
/// by it. A publisher holds at most two unsent (iceoryx2's default); a third
/// `loan` fails.
#[derive(Debug)]
pub struct IceoryxLoan<M: Message> {
    sample: iceoryx2::sample_mut::SampleMut<iceoryx2::service::ipc::Service, M, ()>,
}

impl<M: Message> std::ops::Deref for IceoryxLoan<M> {
    type Target = M;
    fn deref(&self) -> &M {
        self.sample.payload()
    }
}

impl<M: Message> std::ops::DerefMut for IceoryxLoan<M> {
    fn deref_mut(&mut self) -> &mut M {
        self.sample.payload_mut()
    }
}

pub struct IceoryxSubscriber<M: Message> {
    port: iceoryx2::port::subscriber::Subscriber<iceoryx2::service::ipc::Service, M, ()>,
}

impl<M: Message> IceoryxPublisher<M> {
    /// Publishes a copy of `message` with iceoryx2's `send_copy`: the comparison
    /// path for the latency benchmark; stages use [`Publish`].
    pub fn publish_copy(&mut self, message: &M) -> Result<(), TransportError> {
        self.port
            .send_copy(*message)
            .map(|_| ())
            .map_err(|e| port_error(M::TOPIC, "send copy", e))
    }
}

impl<M: Message> Publish<M> for IceoryxPublisher<M> {
    type Loan = IceoryxLoan<M>;

    /// The sample is in shared memory; `M::default()` is written straight into it.
    fn loan(&mut self) -> Result<IceoryxLoan<M>, TransportError> {
        self.port
            .loan()
            .map(|sample| IceoryxLoan { sample })
            .map_err(|e| port_error(M::TOPIC, "loan", e))
    }

    fn send(&mut self, loan: IceoryxLoan<M>) -> Result<(), TransportError> {
        loan.sample
            .send()
            .map(|_| ())
            .map_err(|e| port_error(M::TOPIC, "send", e))
    }
}

impl<M: Message> Subscribe<M> for IceoryxSubscriber<M> {
    fn receive(&mut self) -> Result<Option<M>, TransportError> {
        self.port
            .receive()
            .map(|sample| sample.map(|sample| *sample.payload()))
            .map_err(|e| port_error(M::TOPIC, "receive", e))
    }
}

impl Transport for Iceoryx {
    type Publisher<M: Message> = IceoryxPublisher<M>;
    type Subscriber<M: Message> = IceoryxSubscriber<M>;

    fn publisher<M: Message>(&self) -> Result<IceoryxPublisher<M>, TransportError> {
        use iceoryx2::port::publisher::PublisherCreateError;
        let port = self
            .service::<M>()?
            .publisher_builder()
            .create()
            .map_err(|e| match e {
                PublisherCreateError::ExceedsMaxSupportedPublishers => {
                    TransportError::PublisherTaken {
                        topic: M::TOPIC,
                        instance: self.instance.clone(),
                    }
                }
                e => port_error(M::TOPIC, "create publisher", e),
            })?;
        Ok(IceoryxPublisher { port })
    }

    fn subscriber<M: Message>(&self) -> Result<IceoryxSubscriber<M>, TransportError> {
        let port = self
            .service::<M>()?
            .subscriber_builder()
            .create()
            .map_err(|e| port_error(M::TOPIC, "create subscriber", e))?;
        Ok(IceoryxSubscriber { port })
    }
}

// ---------------------------------------------------------------------------
// In process

/// Subscribers of one topic, and a generation that changes when one joins.
#[derive(Default)]
struct TopicRegistry {
    senders: Mutex<Vec<Box<dyn Any + Send>>>,
    generation: AtomicU64,
}

/// Channels between threads of one process. Publishing and receiving take no lock;
/// only joining a topic does.
#[derive(Clone, Default)]
pub struct InProcess {
    topics: Arc<Mutex<HashMap<&'static str, Arc<TopicRegistry>>>>,
}

impl InProcess {
    pub fn new() -> Self {
        Self::default()
    }

    fn registry(&self, topic: &'static str) -> Arc<TopicRegistry> {
        let mut topics = self
            .topics
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        Arc::clone(topics.entry(topic).or_default())
    }
}

pub struct InProcessPublisher<M: Message> {
    registry: Arc<TopicRegistry>,
    seen_generation: u64,
    senders: Vec<SyncSender<M>>,
}

pub struct InProcessSubscriber<M: Message> {
    receiver: Receiver<M>,
}

/// A message held by value until [`Publish::send`] copies it into the channels.
#[derive(Debug)]
pub struct InProcessLoan<M: Message> {
    message: M,
}

impl<M: Message> std::ops::Deref for InProcessLoan<M> {
    type Target = M;
    fn deref(&self) -> &M {
        &self.message
    }
}

impl<M: Message> std::ops::DerefMut for InProcessLoan<M> {
    fn deref_mut(&mut self) -> &mut M {
        &mut self.message
    }
}

impl<M: Message> Publish<M> for InProcessPublisher<M> {
    type Loan = InProcessLoan<M>;

    fn loan(&mut self) -> Result<InProcessLoan<M>, TransportError> {
        Ok(InProcessLoan {
            message: M::default(),
        })
    }

    fn send(&mut self, loan: InProcessLoan<M>) -> Result<(), TransportError> {
        let generation = self.registry.generation.load(Ordering::Acquire);
        if generation != self.seen_generation {
            // A subscriber joined: pick up the new sender list (rare, at start-up).
            let senders = self
                .registry
                .senders
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            self.senders = senders
                .iter()
                .filter_map(|sender| sender.downcast_ref::<SyncSender<M>>().cloned())
                .collect();
            self.seen_generation = generation;
        }
        // A subscriber that has gone away is skipped, as iceoryx2 does. One that is
        // SUBSCRIBER_BUFFER behind loses this message (iceoryx2 would lose its
        // oldest instead); sequence numbers show the gap either way.
        for sender in &self.senders {
            let _ = sender.try_send(loan.message);
        }
        Ok(())
    }
}

impl<M: Message> Subscribe<M> for InProcessSubscriber<M> {
    fn receive(&mut self) -> Result<Option<M>, TransportError> {
        match self.receiver.try_recv() {
            Ok(message) => Ok(Some(message)),
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => Ok(None),
        }
    }
}

impl Transport for InProcess {
    type Publisher<M: Message> = InProcessPublisher<M>;
    type Subscriber<M: Message> = InProcessSubscriber<M>;

    fn publisher<M: Message>(&self) -> Result<InProcessPublisher<M>, TransportError> {
        Ok(InProcessPublisher {
            registry: self.registry(M::TOPIC),
            seen_generation: u64::MAX,
            senders: Vec::new(),
        })
    }

    fn subscriber<M: Message>(&self) -> Result<InProcessSubscriber<M>, TransportError> {
        let registry = self.registry(M::TOPIC);
        let (sender, receiver) = sync_channel::<M>(SUBSCRIBER_BUFFER);
        registry
            .senders
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .push(Box::new(sender));
        registry.generation.fetch_add(1, Ordering::AcqRel);
        Ok(InProcessSubscriber { receiver })
    }
}
