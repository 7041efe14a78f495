//! RIHS01 hashes computed here against the values ROS 2 itself generates.
//!
//! Every expected value is quoted from rosidl_generator_c's output, the
//! `<TYPE>__EXPECTED_HASH` tables of generated `*__description.c` files
//! built against ROS 2 Jazzy's interface packages (for example
//! zhaohuajing/compare_flexbe_ws, build/gpd_ros/rosidl_generator_c/gpd_ros/
//! msg/detail/grasp_config_list__description.c for Time, Header, Point and
//! Vector3), and, for std_msgs/String, from ros2/rmw_zenoh docs/design.md's
//! key expression examples. padtrack_msgs/Health is checked against the
//! Python `rosbags` implementation in tests/rosbags.rs.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use padtrack_ros2::msg::{
    CAMERA_INFO, COMPRESSED_IMAGE, HEADER, POINT, POSE, POSE_ARRAY, POSE_STAMPED,
    POSE_WITH_COVARIANCE, POSE_WITH_COVARIANCE_STAMPED, QUATERNION, REGION_OF_INTEREST,
    STRING_MESSAGE, TF_MESSAGE, TIME, TRANSFORM, TRANSFORM_STAMPED, TWIST, VECTOR3,
};
use padtrack_ros2::type_hash::TypeDescription;

const ROS_GENERATED: &[(&TypeDescription, &str)] = &[
    (
        &TIME,
        "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    ),
    (
        &HEADER,
        "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
    ),
    (
        &STRING_MESSAGE,
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    ),
    (
        &POINT,
        "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881",
    ),
    (
        &VECTOR3,
        "RIHS01_cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d",
    ),
    (
        &QUATERNION,
        "RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684",
    ),
    (
        &POSE,
        "RIHS01_d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa",
    ),
    (
        &POSE_STAMPED,
        "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    ),
    (
        &POSE_ARRAY,
        "RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0",
    ),
    (
        &POSE_WITH_COVARIANCE,
        "RIHS01_9a7c0fd234b7f45c6098745ecccd773ca1085670e64107135397aee31c02e1bb",
    ),
    (
        &POSE_WITH_COVARIANCE_STAMPED,
        "RIHS01_26432f9803e43727d3c8f668d1fdb3c630f548af631e2f4e31382371bfea3b6e",
    ),
    (
        &TRANSFORM,
        "RIHS01_beb83fbe698636351461f6f35d1abb20010c43d55374d81bd041f1ba2581fddc",
    ),
    (
        &TRANSFORM_STAMPED,
        "RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206",
    ),
    (
        &TWIST,
        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    ),
    (
        &TF_MESSAGE,
        "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    ),
    (
        &CAMERA_INFO,
        "RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275",
    ),
    (
        &COMPRESSED_IMAGE,
        "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a",
    ),
    (
        &REGION_OF_INTEREST,
        "RIHS01_ad16bcba5f9131dcdba6fbded19f726f5440e3c513b4fb586dd3027eeed8abb1",
    ),
];

#[test]
fn every_type_hash_matches_the_one_ros_2_generates() {
    let wrong: Vec<String> = ROS_GENERATED
        .iter()
        .filter(|(description, expected)| description.type_hash().to_string() != *expected)
        .map(|(description, expected)| {
            format!(
                "{}: computed {}, ROS 2 generates {expected}",
                description.type_name,
                description.type_hash()
            )
        })
        .collect();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_hashed_json_is_pythons_json_dumps_layout() {
    // What rosidl_generator_type_description hashes for std_msgs/String:
    // separators ", " and ": ", no default_value, no referenced types.
    assert_eq!(
        STRING_MESSAGE.hashable_json(),
        "{\"type_description\": {\"type_name\": \"std_msgs/msg/String\", \"fields\": \
         [{\"name\": \"data\", \"type\": {\"type_id\": 17, \"capacity\": 0, \
         \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}, \
         \"referenced_type_descriptions\": []}"
    );
}

#[test]
fn referenced_types_are_every_nested_type_once_sorted_by_name() {
    let names: Vec<&str> = TF_MESSAGE
        .referenced_types()
        .iter()
        .map(|t| t.type_name)
        .collect();
    assert_eq!(
        names,
        [
            "builtin_interfaces/msg/Time",
            "geometry_msgs/msg/Quaternion",
            "geometry_msgs/msg/Transform",
            "geometry_msgs/msg/TransformStamped",
            "geometry_msgs/msg/Vector3",
            "std_msgs/msg/Header",
        ]
    );
}
