<?xml version="1.0" encoding="UTF-8" ?>
<!--
  flexarm's Fast DDS profile: the default data writer of every flexarm node process
  (flexarm_control/ros_interface/dds_profile.py points FASTRTPS_DEFAULT_PROFILES_FILE here
  unless the user has a profile of their own). Two writer times and the heartbeat piggyback
  differ from Fast DDS's defaults; ROS QoS (reliability, history, durability) is still set
  by each publisher.

  nackSupressionDuration 10 ms (default 0): a reliable writer restarts this timer for every
  sample it sends to every remote reader; at 0 each restart wakes the process's event
  thread (dds.ev) to expire it at once, several wake-ups a lockstep step. Running for
  10 ms, the timer is still armed when the next samples go out and nothing is woken.
  The price: a NACK for a sample sent less than 10 ms earlier is ignored, and the reader
  asks again at the next heartbeat.

  heartbeatPeriod 100 ms (default 3 s): bounds that retry, so a lost sample that stalls a
  lockstep loop is resent within about 0.1 s, not 3 s.

  disable_heartbeat_piggyback: a reliable writer with a history of one sample (every
  real-time topic) otherwise puts a heartbeat on each sample, and each heartbeat restarts
  every remote reader's response timer: a wake-up of the reader process's event thread a
  sample, about one a millisecond in each node process at 1 kHz. Without it, readers are
  asked for their acknowledgements by the periodic heartbeat above, so a lost sample is
  asked for again within about 0.1 s (a lockstep loop, which sends nothing until the lost
  sample's answer comes, got no piggybacked heartbeat for it anyway).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="flexarm_default_writer" is_default_profile="true">
      <qos>
        <disable_heartbeat_piggyback>true</disable_heartbeat_piggyback>
      </qos>
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
        <nackSupressionDuration>
          <sec>0</sec>
          <nanosec>10000000</nanosec>
        </nackSupressionDuration>
      </times>
    </data_writer>
  </profiles>
</dds>
