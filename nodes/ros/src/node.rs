//! A ROS 2 node on ros2-client with what ros2-client leaves out: the domain from
//! `ROS_DOMAIN_ID`, `--ros-args` (remaps, `__ns`, `__node`, `-p`, `--params-file`), typed
//! parameters with validation served through the rcl_interfaces parameter services, `/clock` as
//! rosgraph_msgs/Clock with `use_sim_time`, explicit rclcpp QoS profiles, and raw CDR endpoints.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use futures::StreamExt;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue,
    ServiceMapping, ServiceTypeName,
};
use tracing::{info, warn};

use morphwing_msgs::{RosMessage, RosService};

use crate::RosError;
use crate::args::RosArgs;
use crate::clock::Clock;
use crate::names;
use crate::params::{ParamValue, ParamsFile};
use crate::qos::{self, QosProfile};
use crate::raw::{RawPublisher, RawSubscription};

/// A check of a parameter value; the error text goes back to the setter.
pub type ParamCheck = Arc<dyn Fn(&ParamValue) -> Result<(), String> + Send + Sync>;

/// A parameter a node declares: name, default (which fixes its type), description and an
/// optional check of the value.
#[derive(Clone)]
pub struct ParamDecl {
    /// Parameter name.
    pub name: String,
    /// Default value; a set of another type is refused (integers are accepted for doubles).
    pub default: ParamValue,
    /// One-line description with the unit.
    pub description: String,
    /// Further check of a value; the error text is returned to the setter.
    pub check: Option<ParamCheck>,
}

impl ParamDecl {
    /// A declaration without a check.
    pub fn new(name: &str, default: ParamValue, description: &str) -> Self {
        Self {
            name: name.into(),
            default,
            description: description.into(),
            check: None,
        }
    }

    /// Adds a check of the value.
    pub fn check(
        mut self,
        f: impl Fn(&ParamValue) -> Result<(), String> + Send + Sync + 'static,
    ) -> Self {
        self.check = Some(Arc::new(f));
        self
    }

    /// A double parameter that must be > 0 (rates, periods, factors).
    pub fn positive(name: &str, default: f64, description: &str) -> Self {
        Self::new(name, ParamValue::Double(default), description).check(|v| match v.as_f64() {
            Some(x) if x > 0.0 && x.is_finite() => Ok(()),
            _ => Err("must be a finite number > 0".into()),
        })
    }

    fn coerce(&self, v: &ParamValue) -> Result<ParamValue, String> {
        let v = match (&self.default, v) {
            (ParamValue::Double(_), ParamValue::Integer(i)) => ParamValue::Double(*i as f64),
            (a, b) if std::mem::discriminant(a) == std::mem::discriminant(b) => b.clone(),
            (a, b) => {
                return Err(format!(
                    "parameter '{}' is of type {}, cannot set it to a {} ({b})",
                    self.name,
                    a.type_name(),
                    b.type_name()
                ));
            }
        };
        if let Some(c) = &self.check {
            c(&v).map_err(|e| format!("parameter '{}' = {v}: {e}", self.name))?;
        }
        Ok(v)
    }
}

/// What a node needs to be created.
#[derive(Clone)]
pub struct NodeSpec {
    /// Default node name (before `-r __node:=`).
    pub name: String,
    /// Default namespace (before `-r __ns:=`), `/` for the root.
    pub namespace: String,
    /// Declared parameters.
    pub params: Vec<ParamDecl>,
}

impl NodeSpec {
    /// A spec with no parameters.
    pub fn new(name: &str, namespace: &str) -> Self {
        Self {
            name: name.into(),
            namespace: namespace.into(),
            params: Vec::new(),
        }
    }

    /// Adds a parameter.
    pub fn param(mut self, p: ParamDecl) -> Self {
        self.params.push(p);
        self
    }
}

/// A parameter changed through the parameter services (or by the node itself).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamChange {
    /// Parameter name.
    pub name: String,
    /// The new value.
    pub value: ParamValue,
}

/// The ROS domain id from `ROS_DOMAIN_ID` (default 0), rejecting values DDS cannot use.
pub fn domain_id_from_env() -> Result<u16, RosError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            // DDS port mapping (7400 + 250 * domain) leaves room for domains 0..=232.
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(RosError::Config(format!(
                "ROS_DOMAIN_ID='{s}' is not a domain id (an integer 0..=232)"
            ))),
        },
    }
}

/// A running ROS 2 node.
pub struct RosNode {
    context: Context,
    node: Node,
    name: String,
    namespace: String,
    ros_args: RosArgs,
    params: Arc<Mutex<BTreeMap<String, ParamValue>>>,
    changes_rx: Option<tokio::sync::mpsc::UnboundedReceiver<ParamChange>>,
    clock: Clock,
    spinner_started: bool,
}

impl RosNode {
    /// Creates the node on the domain `ROS_DOMAIN_ID`, with its name, namespace and parameter
    /// values from `ros_args` (remaps `__node`/`__ns`, parameter files, `-p`), in that order of
    /// precedence over the declared defaults.
    pub fn new(spec: NodeSpec, ros_args: &RosArgs) -> Result<Self, RosError> {
        let domain = domain_id_from_env()?;
        Self::with_domain(spec, ros_args, domain)
    }

    /// As [`RosNode::new`] on an explicit domain.
    pub fn with_domain(spec: NodeSpec, ros_args: &RosArgs, domain: u16) -> Result<Self, RosError> {
        let (name, namespace) = names::node_identity(&spec.name, &spec.namespace, &ros_args.remaps)
            .map_err(|e| RosError::Config(format!("node name: {e}")))?;
        let fqn = if namespace == "/" {
            format!("/{name}")
        } else {
            format!("{namespace}/{name}")
        };

        // Parameter values: defaults, then parameter files, then -p (later wins).
        let decls: Arc<Vec<ParamDecl>> = Arc::new(spec.params.clone());
        let mut values: BTreeMap<String, ParamValue> = decls
            .iter()
            .map(|d| (d.name.clone(), d.default.clone()))
            .collect();
        let mut use_sim_time = false;
        let mut overrides: Vec<(String, ParamValue, String)> = Vec::new();
        for path in &ros_args.params_files {
            let f = ParamsFile::read(path).map_err(|e| RosError::Config(e.to_string()))?;
            for (k, v) in f.for_node(&fqn) {
                overrides.push((k, v, format!("{}", path.display())));
            }
        }
        for p in &ros_args.params {
            if p.node.as_deref().is_some_and(|n| n != name) {
                continue;
            }
            overrides.push((p.name.clone(), p.value.clone(), "-p".into()));
        }
        for (k, v, source) in overrides {
            if k == "use_sim_time" {
                use_sim_time = v.as_bool().ok_or_else(|| {
                    RosError::Config(format!("{source}: use_sim_time must be a bool, got {v}"))
                })?;
                continue;
            }
            match decls.iter().find(|d| d.name == k) {
                Some(d) => {
                    let v = d
                        .coerce(&v)
                        .map_err(|e| RosError::Config(format!("{source}: {e}")))?;
                    values.insert(k, v);
                }
                None => warn!(
                    "{source}: node {fqn} has no parameter '{k}' (known: {}); ignored",
                    decls
                        .iter()
                        .map(|d| d.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }
        }

        let params = Arc::new(Mutex::new(values.clone()));
        let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
        let clock = Clock::system();
        clock.set_use_sim_time(use_sim_time);

        let mut options = NodeOptions::new().enable_rosout(!ros_args.disable_rosout_logs);
        for (k, v) in &values {
            options = options.declare_parameter(k, ParameterValue::from(v.clone()));
        }
        let vdecls = Arc::clone(&decls);
        options = options.parameter_validator(Box::new(move |n: &str, v: &ParameterValue| {
            if n == "use_sim_time" {
                return match v {
                    ParameterValue::Boolean(_) => Ok(()),
                    _ => Err("use_sim_time must be a bool".into()),
                };
            }
            let Some(d) = vdecls.iter().find(|d| d.name == n) else {
                return Err(format!("no parameter '{n}'"));
            };
            let pv =
                ParamValue::try_from(v).map_err(|_| format!("parameter '{n}' cannot be unset"))?;
            d.coerce(&pv).map(|_| ())
        }));
        let adecls = Arc::clone(&decls);
        let aparams = Arc::clone(&params);
        let aclock = clock.clone();
        options = options.parameter_set_action(Box::new(move |n: &str, v: &ParameterValue| {
            if n == "use_sim_time" {
                if let ParameterValue::Boolean(b) = v {
                    aclock.set_use_sim_time(*b);
                }
                return Ok(());
            }
            let Ok(pv) = ParamValue::try_from(v) else {
                return Err(format!("parameter '{n}' cannot be unset"));
            };
            let pv = match adecls.iter().find(|d| d.name == n) {
                Some(d) => d.coerce(&pv)?,
                None => pv,
            };
            if let Ok(mut g) = aparams.lock() {
                g.insert(n.to_string(), pv.clone());
            }
            info!("parameter {n} set to {pv}");
            let _ = tx.send(ParamChange {
                name: n.to_string(),
                value: pv,
            });
            Ok(())
        }));

        let context =
            Context::with_options(ContextOptions::new().domain_id(domain)).map_err(|e| {
                RosError::Dds(format!(
                    "creating the DDS participant on domain {domain}: {e:?}"
                ))
            })?;
        let node_name = NodeName::new(&namespace, &name)
            .map_err(|e| RosError::Config(format!("node name {fqn}: {e:?}")))?;
        let node = context
            .new_node(node_name, options)
            .map_err(|e| RosError::Dds(format!("creating node {fqn}: {e:?}")))?;
        if use_sim_time {
            let _ = node.set_parameter("use_sim_time", ParameterValue::Boolean(true));
        }
        info!("node {fqn} on ROS domain {domain}");
        Ok(Self {
            context,
            node,
            name,
            namespace,
            ros_args: ros_args.clone(),
            params,
            changes_rx: Some(rx),
            clock,
            spinner_started: false,
        })
    }

    /// Starts the ros2-client spinner (graph, parameter services) and, when `use_sim_time` may be
    /// used, the `/clock` subscription, as tokio tasks. Call once, from inside a tokio runtime.
    pub fn start(&mut self) -> Result<(), RosError> {
        if self.spinner_started {
            return Ok(());
        }
        let spinner = self
            .node
            .spinner()
            .map_err(|e| RosError::Dds(format!("starting the spinner: {e:?}")))?;
        tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                warn!("ROS spinner stopped: {e:?}");
            }
        });
        // /clock as rosgraph_msgs/Clock, always subscribed so that use_sim_time can be switched
        // on at run time.
        let sub = self
            .subscription::<morphwing_msgs::rosgraph_msgs::msg::Clock>("/clock", &qos::clock())?;
        let clock = self.clock.clone();
        tokio::spawn(async move {
            let mut stream = Box::pin(sub.async_stream());
            while let Some(m) = stream.next().await {
                match m {
                    Ok((c, _)) => clock.set_sim_time(c.clock.to_nanos()),
                    Err(e) => warn!("/clock: {e:?}"),
                }
            }
        });
        self.spinner_started = true;
        Ok(())
    }

    /// Node name (after remapping).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Node namespace (after remapping), `/` for the root.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// Fully qualified node name.
    pub fn fully_qualified_name(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.name)
        } else {
            format!("{}/{}", self.namespace, self.name)
        }
    }

    /// The ROS domain id.
    pub fn domain_id(&self) -> u16 {
        self.context.domain_id()
    }

    /// The node's clock (system, or /clock with use_sim_time).
    pub fn clock(&self) -> &Clock {
        &self.clock
    }

    /// The ros2-client context.
    pub fn context(&self) -> &Context {
        &self.context
    }

    /// The ros2-client node (shared), e.g. for `Publisher::wait_for_subscription`.
    pub fn node(&self) -> &Node {
        &self.node
    }

    /// The ros2-client node.
    pub fn inner(&mut self) -> &mut Node {
        &mut self.node
    }

    /// Resolves a topic or service name: expansion against the namespace, then `-r` remaps.
    pub fn resolve(&self, name: &str) -> Result<String, RosError> {
        names::resolve(name, &self.ros_args.remaps, &self.name, &self.namespace)
            .map_err(|e| RosError::Config(format!("topic or service name '{name}': {e}")))
    }

    fn ros_name(&self, name: &str) -> Result<(String, Name), RosError> {
        let resolved = self.resolve(name)?;
        let n = Name::parse(&resolved)
            .map_err(|e| RosError::Config(format!("name '{resolved}': {e:?}")))?;
        Ok((resolved, n))
    }

    fn type_name(full: &str) -> Result<MessageTypeName, RosError> {
        let parts: Vec<&str> = full.split('/').collect();
        match parts.as_slice() {
            [pkg, "msg", t] | [pkg, t] => Ok(MessageTypeName::new(pkg, t)),
            _ => Err(RosError::Config(format!(
                "'{full}' is not a message type name"
            ))),
        }
    }

    /// A typed publisher on `topic` (resolved) with `qos`.
    pub fn publisher<M: RosMessage + ros2_client::Message>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<ros2_client::Publisher<M>, RosError> {
        let (resolved, name) = self.ros_name(topic)?;
        let t = self
            .node
            .create_topic(&name, Self::type_name(M::TYPE_NAME)?, qos)
            .map_err(|e| RosError::Dds(format!("topic {resolved}: {e:?}")))?;
        self.node
            .create_publisher::<M>(&t, Some(qos.clone()))
            .map_err(|e| RosError::Dds(format!("publisher {resolved}: {e:?}")))
    }

    /// A typed subscription on `topic` (resolved) with `qos`.
    pub fn subscription<M: RosMessage + ros2_client::Message + 'static>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<ros2_client::Subscription<M>, RosError> {
        let (resolved, name) = self.ros_name(topic)?;
        let t = self
            .node
            .create_topic(&name, Self::type_name(M::TYPE_NAME)?, qos)
            .map_err(|e| RosError::Dds(format!("topic {resolved}: {e:?}")))?;
        self.node
            .create_subscription::<M>(&t, Some(qos.clone()))
            .map_err(|e| RosError::Dds(format!("subscription {resolved}: {e:?}")))
    }

    fn service_type(full: &str) -> Result<ServiceTypeName, RosError> {
        let parts: Vec<&str> = full.split('/').collect();
        match parts.as_slice() {
            [pkg, "srv", t] | [pkg, t] => Ok(ServiceTypeName::new(pkg, t)),
            _ => Err(RosError::Config(format!(
                "'{full}' is not a service type name"
            ))),
        }
    }

    /// A service server on `name` (resolved), with the Enhanced mapping rmw_fastrtps uses.
    pub fn service<S: RosService>(
        &mut self,
        name: &str,
    ) -> Result<ros2_client::Server<S::Request, S::Response>, RosError>
    where
        S::Request: ros2_client::Message + 'static,
        S::Response: ros2_client::Message + 'static,
    {
        let (resolved, n) = self.ros_name(name)?;
        self.node
            .create_server::<S::Request, S::Response>(
                ServiceMapping::Enhanced,
                &n,
                &Self::service_type(S::TYPE_NAME)?,
                qos::services(),
                qos::services(),
            )
            .map_err(|e| RosError::Dds(format!("service {resolved}: {e:?}")))
    }

    /// A [`crate::services::Responder`] for this node's servers: responses that wait until the
    /// requesting client can receive them.
    pub fn responder(&self) -> crate::services::Responder {
        crate::services::Responder::new(self.context.domain_participant())
    }

    /// A service client of `name` (resolved), with the Enhanced mapping.
    pub fn client<S: RosService>(
        &mut self,
        name: &str,
    ) -> Result<ros2_client::Client<S::Request, S::Response>, RosError>
    where
        S::Request: ros2_client::Message + 'static,
        S::Response: ros2_client::Message + 'static,
    {
        let (resolved, n) = self.ros_name(name)?;
        self.node
            .create_client::<S::Request, S::Response>(
                ServiceMapping::Enhanced,
                &n,
                &Self::service_type(S::TYPE_NAME)?,
                qos::services(),
                qos::services(),
            )
            .map_err(|e| RosError::Dds(format!("client {resolved}: {e:?}")))
    }

    /// A raw-CDR subscription of any type (for the recorder). `topic` is resolved.
    pub fn raw_subscription(
        &self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<RawSubscription, RosError> {
        let resolved = self.resolve(topic)?;
        RawSubscription::new(
            &self.context.domain_participant(),
            &resolved,
            type_name,
            qos,
        )
    }

    /// A raw-CDR publisher of any type (for the player). `topic` is resolved.
    pub fn raw_publisher(
        &self,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<RawPublisher, RosError> {
        let resolved = self.resolve(topic)?;
        RawPublisher::new(
            &self.context.domain_participant(),
            &resolved,
            type_name,
            qos,
        )
    }

    /// The current value of a declared parameter.
    pub fn param(&self, name: &str) -> Option<ParamValue> {
        self.params.lock().ok().and_then(|g| g.get(name).cloned())
    }

    /// A declared double parameter (integers widen).
    pub fn param_f64(&self, name: &str) -> Result<f64, RosError> {
        self.param(name)
            .and_then(|v| v.as_f64())
            .ok_or_else(|| RosError::Config(format!("parameter '{name}' is not a number")))
    }

    /// A declared integer parameter.
    pub fn param_i64(&self, name: &str) -> Result<i64, RosError> {
        self.param(name)
            .and_then(|v| v.as_i64())
            .ok_or_else(|| RosError::Config(format!("parameter '{name}' is not an integer")))
    }

    /// A declared bool parameter.
    pub fn param_bool(&self, name: &str) -> Result<bool, RosError> {
        self.param(name)
            .and_then(|v| v.as_bool())
            .ok_or_else(|| RosError::Config(format!("parameter '{name}' is not a bool")))
    }

    /// A declared string parameter.
    pub fn param_string(&self, name: &str) -> Result<String, RosError> {
        self.param(name)
            .and_then(|v| v.as_str().map(str::to_string))
            .ok_or_else(|| RosError::Config(format!("parameter '{name}' is not a string")))
    }

    /// The stream of parameter changes made through the parameter services. Can be taken once.
    pub fn take_param_changes(
        &mut self,
    ) -> Option<tokio::sync::mpsc::UnboundedReceiver<ParamChange>> {
        self.changes_rx.take()
    }

    /// Sets a parameter from the node itself (validated like a remote set).
    pub fn set_param(&self, name: &str, value: ParamValue) -> Result<(), RosError> {
        self.node
            .set_parameter(name, ParameterValue::from(value))
            .map_err(RosError::Config)
    }
}
