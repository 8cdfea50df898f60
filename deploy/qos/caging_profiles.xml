<?xml version="1.0" encoding="UTF-8" ?>
<!-- The one QoS profile file of the distributed system. Every participant loads it (caging::dds::Bus), and picks a
     participant profile by transport: "caging_shm" (shared memory between processes on one host, UDP for discovery),
     "caging_udp" (UDPv4 only: across hosts, or when packets must be visible to tshark). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <!-- Where multicast does not reach (loopback in containers), discovery falls back to unicast initial peers,
           one port pair per participant id on the host: the default range of 4 would hide all but the first four
           participants of a mission from each other. 64 covers a 60-robot team on one host. -->
      <transport_descriptor>
        <transport_id>caging_udpv4</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>64</maxInitialPeersRange>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>caging_shm_segment</transport_id>
        <type>SHM</type>
        <maxInitialPeersRange>64</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>

    <!-- Fast DDS statistics topics (_fastdds_statistics_*, for DDS tools that read them) are switched on by adding,
         inside <rtps> of the profile in use:
           <propertiesPolicy><properties><property>
             <name>fastdds.statistics</name>
             <value>HISTORY_LATENCY_TOPIC;NETWORK_LATENCY_TOPIC;PUBLICATION_THROUGHPUT_TOPIC;SUBSCRIPTION_THROUGHPUT_TOPIC</value>
           </property></properties></propertiesPolicy>
         They cost CPU in every participant, so they are off here. caging-monitor lists the statistics topics it
         discovers, with their writers (tested: Monitor.ListsTheStatisticsTopicsTheProfileFileSwitchesOn). -->
    <participant profile_name="caging_shm">
      <rtps>
        <builtin>
          <discovery_config>
            <!-- The backstop for a participant that vanished: liveliness and deadlines detect it sooner. -->
            <leaseDuration><sec>20</sec></leaseDuration>
            <leaseAnnouncement><sec>3</sec></leaseAnnouncement>
            <!-- A participant announces itself every 0.1 s for its first 1.5 s (the default: 5 times over 0.5 s).
                 On a busy host the last process of a mission starts up to half a second after the first, and where
                 the first exchange between two participants was lost they found each other only at the next
                 announcement, 3 s later: 4 of 36 12-robot missions on one CPU took 3.5 s to match instead of
                 0.4-0.6 s, none of 39 with this. -->
            <initialAnnouncements><count>15</count><period><nanosec>100000000</nanosec></period></initialAnnouncements>
          </discovery_config>
        </builtin>
        <userTransports>
          <transport_id>caging_shm_segment</transport_id>
          <transport_id>caging_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <participant profile_name="caging_udp">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>20</sec></leaseDuration>
            <leaseAnnouncement><sec>3</sec></leaseAnnouncement>
            <initialAnnouncements><count>15</count><period><nanosec>100000000</nanosec></period></initialAnnouncements>
          </discovery_config>
        </builtin>
        <userTransports>
          <transport_id>caging_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <!-- The control loop's samples: every tick must arrive (lockstep), in order, and only recent ticks matter. -->
    <data_writer profile_name="control">
      <!-- Heartbeats every 50 ms: a lost sample is repaired within a few periods, not after the 3 s default. -->
      <times>
        <initialHeartbeatDelay><sec>0</sec><nanosec>1000000</nanosec></initialHeartbeatDelay>
        <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
        <!-- A sample sent is not resent on a NACK for 20 ms (Fast DDS's default is 0). The writer arms a timer for
             that with every sample, one per reader, and with a duration of 0 it has always run out: each write
             then wakes Fast DDS's event thread once per reader to arm it again (two thread switches each; a
             lockstep tick has 3 + robots writes). Armed for 20 ms it is still running at the next writes of a
             lockstep tick, which arm nothing. A lost sample is repaired at the periodic heartbeat (50 ms),
             when the 20 ms have passed, as before. -->
        <nackSupressionDuration><sec>0</sec><nanosec>20000000</nanosec></nackSupressionDuration>
      </times>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>8</depth></historyQos>
        <!-- One instance per robot: Fast DDS's default of 10 instances would silently drop robots beyond ten. -->
        <resourceLimitsQos>
          <max_samples>2400</max_samples>
          <max_instances>300</max_instances>
          <max_samples_per_instance>8</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <publishMode><kind>SYNCHRONOUS</kind></publishMode>
        <!-- No heartbeat with every sample. Fast DDS 2.9 adds one to every sample of a writer whose history is
             full, which a KEEP_LAST history always is, and sends it to every reader (a profile shows it flushing
             a shared-memory push of its own). Without: 3-robot lockstep missions 14 % more ticks a second
             (docs/benchmarks.md). A lost sample is repaired at the periodic heartbeat (50 ms): a lockstep tick
             waiting for it writes nothing else that could carry one anyway. Realtime writers (control_realtime)
             and the status (status) keep the heartbeat with every sample: there the next period's sample
             repairs a lost one at once, where a 50 ms wait would hold every later sample of the writer back
             (in-order delivery) and make its readers take it for silent. -->
        <disable_heartbeat_piggyback>true</disable_heartbeat_piggyback>
        <!-- Data-sharing (automatic for bounded unkeyed types on one host) lets a reader that joins mid-run lose
             samples of a KEEP_LAST history; the lockstep cycle cannot lose one. Shared memory transport stays. -->
        <data_sharing><kind>OFF</kind></data_sharing>
      </qos>
    </data_writer>
    <data_reader profile_name="control">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>8</depth></historyQos>
        <!-- One instance per robot: Fast DDS's default of 10 instances would silently drop robots beyond ten. -->
        <resourceLimitsQos>
          <max_samples>2400</max_samples>
          <max_instances>300</max_instances>
          <max_samples_per_instance>8</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <data_sharing><kind>OFF</kind></data_sharing>
      </qos>
    </data_reader>

    <!-- The coordinator's status, in both modes: the control writer with a heartbeat on every sample (see
         above); a standby coordinator takes three silent periods for a dead leader. VOLATILE: a TRANSIENT_LOCAL
         writer and recorder's reader, keeping the last 512 periods for a restarted coordinator's gap, were tried
         and cost the realtime coordinator 5-10 % more CPU in every mission (docs/faults.md). -->
    <data_writer profile_name="status">
      <times>
        <initialHeartbeatDelay><sec>0</sec><nanosec>1000000</nanosec></initialHeartbeatDelay>
        <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
      </times>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>8</depth></historyQos>
        <resourceLimitsQos>
          <max_samples>2400</max_samples>
          <max_instances>300</max_instances>
          <max_samples_per_instance>8</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <publishMode><kind>SYNCHRONOUS</kind></publishMode>
        <data_sharing><kind>OFF</kind></data_sharing>
      </qos>
    </data_writer>

    <!-- Realtime mode: the same, plus a DEADLINE of five control periods (50 ms at dt = 0.01 s) per instance, so
         a robot, the environment or the coordinator that falls silent is noticed and counted. -->
    <data_writer profile_name="control_realtime">
      <times>
        <initialHeartbeatDelay><sec>0</sec><nanosec>1000000</nanosec></initialHeartbeatDelay>
        <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
      </times>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>8</depth></historyQos>
        <!-- One instance per robot: Fast DDS's default of 10 instances would silently drop robots beyond ten. -->
        <resourceLimitsQos>
          <max_samples>2400</max_samples>
          <max_instances>300</max_instances>
          <max_samples_per_instance>8</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <publishMode><kind>SYNCHRONOUS</kind></publishMode>
        <data_sharing><kind>OFF</kind></data_sharing>
        <deadline><period><sec>0</sec><nanosec>50000000</nanosec></period></deadline>
      </qos>
    </data_writer>
    <data_reader profile_name="control_realtime">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>8</depth></historyQos>
        <!-- One instance per robot: Fast DDS's default of 10 instances would silently drop robots beyond ten. -->
        <resourceLimitsQos>
          <max_samples>2400</max_samples>
          <max_instances>300</max_instances>
          <max_samples_per_instance>8</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <data_sharing><kind>OFF</kind></data_sharing>
        <deadline><period><sec>0</sec><nanosec>50000000</nanosec></period></deadline>
      </qos>
    </data_reader>

    <!-- A reader that only watches: a standby coordinator's of the leader's status, the monitor's, the fault
         tool's. Best effort, so that no writer waits for its acknowledgements: a watcher killed under a Discovery
         Server stays matched until its lease (20 s) ends, and a restarted coordinator waiting for its gap's first
         status to be acknowledged by every reader waited the whole 2 s for it (docs/faults.md). A watcher misses a
         sample now and then; a standby takes three silent periods for a dead leader. -->
    <data_reader profile_name="watch">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>8</depth></historyQos>
        <resourceLimitsQos>
          <max_samples>2400</max_samples>
          <max_instances>300</max_instances>
          <max_samples_per_instance>8</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>BEST_EFFORT</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <data_sharing><kind>OFF</kind></data_sharing>
      </qos>
    </data_reader>

    <!-- What is kept for late joiners: who is on the bus (Announce), the end of the mission (MissionEnd). -->
    <data_writer profile_name="announce">
      <!-- A late joiner gets the announcement at the next heartbeat: keep it short. -->
      <times>
        <initialHeartbeatDelay><sec>0</sec><nanosec>1000000</nanosec></initialHeartbeatDelay>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
        <resourceLimitsQos>
          <max_samples>300</max_samples>
          <max_instances>300</max_instances>
          <max_samples_per_instance>1</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <!-- Data-sharing (automatic for bounded unkeyed types such as MissionEnd) keeps a segment in /dev/shm per
             endpoint, which a killed process leaves behind; these samples are too few to gain from it. -->
        <data_sharing><kind>OFF</kind></data_sharing>
      </qos>
    </data_writer>
    <data_reader profile_name="announce">
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos>
        <resourceLimitsQos>
          <max_samples>300</max_samples>
          <max_instances>300</max_instances>
          <max_samples_per_instance>1</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <!-- Data-sharing (automatic for bounded unkeyed types such as MissionEnd) keeps a segment in /dev/shm per
             endpoint, which a killed process leaves behind; these samples are too few to gain from it. -->
        <data_sharing><kind>OFF</kind></data_sharing>
      </qos>
    </data_reader>
  </profiles>
</dds>
