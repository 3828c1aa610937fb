<?xml version="1.0" encoding="UTF-8" ?>
<!--
  CA3P Fast DDS profile (loaded through FASTRTPS_DEFAULT_PROFILES_FILE, see
  ca3p_msgs_py.environment.ros_environment).

  The default shared-memory segment (512 KB) is too small for a 640x480 rgb8 image (921 600 bytes):
  with best-effort QoS most frames are then silently dropped. This profile gives every participant
  a 16 MB shared-memory segment, and keeps UDPv4 for discovery and for peers on other hosts.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>ca3p_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>ca3p_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="ca3p_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>ca3p_shm</transport_id>
        <transport_id>ca3p_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
