"""The wire without ROS: CDR bytes, the topic contract (names, fields, QoS as data) and the codecs."""
