<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile: more frequent initial discovery announcements, so that two
  processes on one machine find each other in well under a second (without it, about half the
  start-ups take ~3 s). Optional; load it with
    export FASTRTPS_DEFAULT_PROFILES_FILE=<this file>
  The tests, the benchmark and `python -m tpp_ros.demo` do that themselves.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="tpp_ros_fast_discovery" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>20</count>
              <period>
                <sec>0</sec>
                <nanosec>100000000</nanosec>
              </period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
