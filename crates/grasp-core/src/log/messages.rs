//! The task's typed channels and their JSON Schemas.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::gripper::{GripperCommand, GripperStatus, ObjectDetection};

use super::{
    TOPIC_ACTION, TOPIC_CONTACTS, TOPIC_GRIPPER, TOPIC_GRIPPER_COMMAND, TOPIC_GRIPPER_JOINTS,
    TOPIC_JOINTS, TOPIC_OBSERVATION, TOPIC_REWARD,
};

/// `/arm/joints`: the arm's joint positions (rad) and velocities (rad/s), in joint order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Joint names, e.g. `iiwa_joint_1` ... `iiwa_joint_7`.
    pub names: Vec<String>,
    /// Joint positions in rad.
    pub position: Vec<f64>,
    /// Joint velocities in rad/s.
    pub velocity: Vec<f64>,
}

/// `/gripper/status`: the Robotiq 3F status block as the device reports it, plus the
/// simulated finger joints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GripperStatusMsg {
    /// The 15 status bytes (gACT ... gCUS).
    pub bytes: Vec<u8>,
    /// The same as 16-bit Modbus input registers.
    pub registers: Vec<u16>,
    /// Finger joint positions in rad, fingers A, B, C (three joints each, proximal first).
    pub finger_positions: Vec<f64>,
    /// Object detected by fingers A, B, C (gDTx: stopped by a contact, opening or closing).
    pub object_detected: [bool; 3],
}

impl GripperStatusMsg {
    /// The message for a status block and the simulated finger joint positions.
    pub fn new(status: &GripperStatus, finger_positions: Vec<f64>) -> Self {
        let contact = |d: ObjectDetection| {
            matches!(
                d,
                ObjectDetection::ContactOpening | ObjectDetection::ContactClosing
            )
        };
        GripperStatusMsg {
            bytes: status.to_bytes().to_vec(),
            registers: status.to_registers().to_vec(),
            finger_positions,
            object_detected: status.detection.map(contact),
        }
    }
}

/// `/gripper/command`: a command write a Modbus client made (FC16), and the whole command
/// block in force after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GripperCommandMsg {
    /// The 15 command bytes in force after the write (rACT ... rFRS).
    pub bytes: Vec<u8>,
    /// The same as the 8 command registers.
    pub registers: Vec<u16>,
    /// First register the client wrote (0 or 0x03E8 based).
    pub address: u16,
    /// The registers the client wrote.
    pub written: Vec<u16>,
    /// The Modbus unit id of the request.
    pub unit: u8,
    /// Which connection wrote it (numbered from 1 in the order they were accepted).
    pub connection: u64,
}

impl GripperCommandMsg {
    /// The message for a write of `written` at `address` that left `command` in force.
    pub fn new(
        command: &GripperCommand,
        address: u16,
        written: Vec<u16>,
        unit: u8,
        connection: u64,
    ) -> Self {
        GripperCommandMsg {
            bytes: command.to_bytes().to_vec(),
            registers: command.to_registers().to_vec(),
            address,
            written,
            unit,
            connection,
        }
    }
}

/// `/action`: the agent's action as given to the environment, before scaling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionMsg {
    /// The action vector.
    pub values: Vec<f64>,
}

/// `/reward`: the step reward and its terms (eq. 4.7.5), by term name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardMsg {
    /// The reward of the step.
    pub total: f64,
    /// Each weighted term, by name.
    pub terms: BTreeMap<String, f64>,
}

/// `/observation`: the observation vector returned for the step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservationMsg {
    /// The observation vector.
    pub values: Vec<f64>,
}

/// One contact between the gripper and the object, in world coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// Contact point in m.
    pub point: [f64; 3],
    /// Unit contact normal, pointing into the object.
    pub normal: [f64; 3],
    /// Normal force magnitude in N.
    pub force: f64,
    /// The gripper link touching: a phalanx (e.g. `finger_a_link_1`) or the palm.
    pub phalanx: String,
}

/// `/contacts`: the step's gripper-object contacts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactsMsg {
    /// The contacts.
    pub contacts: Vec<Contact>,
}

/// The episode header, stored as the Metadata record [`EPISODE_METADATA`](super::EPISODE_METADATA):
/// what `trigrasp replay` needs to re-simulate the episode.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpisodeHeader {
    /// The environment's seed for this episode.
    pub seed: u64,
    /// The environment configuration as JSON.
    pub config_json: String,
    /// The object grasped.
    pub object_id: String,
    /// The trigrasp version that wrote the log.
    pub trigrasp_version: String,
}

impl EpisodeHeader {
    /// A header written by this build of trigrasp.
    pub fn new(seed: u64, config_json: impl Into<String>, object_id: impl Into<String>) -> Self {
        EpisodeHeader {
            seed,
            config_json: config_json.into(),
            object_id: object_id.into(),
            trigrasp_version: env!("CARGO_PKG_VERSION").into(),
        }
    }

    /// As MCAP metadata (string to string).
    pub fn to_map(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("seed".to_string(), self.seed.to_string()),
            ("config_json".to_string(), self.config_json.clone()),
            ("object_id".to_string(), self.object_id.clone()),
            (
                "trigrasp_version".to_string(),
                self.trigrasp_version.clone(),
            ),
        ])
    }

    /// From MCAP metadata; the name of the first missing or malformed key otherwise.
    pub fn from_map(map: &BTreeMap<String, String>) -> Result<Self, String> {
        let get = |key: &str| map.get(key).cloned().ok_or_else(|| key.to_string());
        Ok(EpisodeHeader {
            seed: get("seed")?
                .parse()
                .map_err(|_| "seed (not an unsigned integer)".to_string())?,
            config_json: get("config_json")?,
            object_id: get("object_id")?,
            trigrasp_version: get("trigrasp_version")?,
        })
    }
}

fn numbers() -> Value {
    json!({ "type": "array", "items": { "type": "number" } })
}

fn object(title: &str, properties: Value) -> Value {
    let required: Vec<String> = properties
        .as_object()
        .map(|p| p.keys().cloned().collect())
        .unwrap_or_default();
    json!({ "title": title, "type": "object", "properties": properties, "required": required })
}

/// Schema name and JSON Schema of a topic's messages: the task's typed channels have named
/// schemas, any other topic a permissive one.
pub(crate) fn schema_for_topic(topic: &str) -> (String, Value) {
    let byte_array =
        || json!({ "type": "array", "items": { "type": "integer", "minimum": 0, "maximum": 255 } });
    let register_array = || json!({ "type": "array", "items": { "type": "integer", "minimum": 0, "maximum": 65535 } });
    let (name, schema) = match topic {
        TOPIC_GRIPPER_COMMAND => (
            "trigrasp.GripperCommand",
            json!({
                "bytes": byte_array(),
                "registers": register_array(),
                "address": { "type": "integer", "minimum": 0, "maximum": 65535 },
                "written": register_array(),
                "unit": { "type": "integer", "minimum": 0, "maximum": 255 },
                "connection": { "type": "integer", "minimum": 0 }
            }),
        ),
        TOPIC_JOINTS | TOPIC_GRIPPER_JOINTS => (
            "trigrasp.JointState",
            json!({
                "names": { "type": "array", "items": { "type": "string" } },
                "position": numbers(),
                "velocity": numbers()
            }),
        ),
        TOPIC_GRIPPER => (
            "trigrasp.GripperStatus",
            json!({
                "bytes": byte_array(),
                "registers": register_array(),
                "finger_positions": numbers(),
                "object_detected": {
                    "type": "array", "items": { "type": "boolean" }, "minItems": 3, "maxItems": 3
                }
            }),
        ),
        TOPIC_ACTION => ("trigrasp.Action", json!({ "values": numbers() })),
        TOPIC_OBSERVATION => ("trigrasp.Observation", json!({ "values": numbers() })),
        TOPIC_REWARD => (
            "trigrasp.Reward",
            json!({
                "total": { "type": "number" },
                "terms": { "type": "object", "additionalProperties": { "type": "number" } }
            }),
        ),
        TOPIC_CONTACTS => {
            let vec3 = json!({ "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3 });
            let contact = object(
                "trigrasp.Contact",
                json!({
                    "point": vec3,
                    "normal": vec3,
                    "force": { "type": "number" },
                    "phalanx": { "type": "string" }
                }),
            );
            (
                "trigrasp.Contacts",
                json!({ "contacts": { "type": "array", "items": contact } }),
            )
        }
        _ => {
            // Unknown topics still get a schema so that Foxglove lists their fields.
            let name = format!("trigrasp.Json{}", topic.replace('/', "."));
            return (name.clone(), json!({ "title": name }));
        }
    };
    (name.to_string(), object(name, schema))
}
