<?xml version="1.0" encoding="UTF-8"?>
<!-- EXAMPLE ONLY: graspd on a robot cell's LAN. Copy it, replace the addresses and
     point CYCLONEDDS_URI at the copy on every host (service and clients alike):
       export CYCLONEDDS_URI=file:///etc/graspd/cyclonedds.xml
     Unicast discovery to a fixed peer list is used rather than multicast, so that
     traffic goes only where it is meant to; uncomment AllowMulticast spdp to use
     multicast discovery on a network that permits it. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <!-- The interface facing the cell's network (name or address). -->
        <NetworkInterface name="eth1"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <!-- <AllowMulticast>spdp</AllowMulticast> -->
      <!-- Largest UDP datagram Cyclone sends: bigger samples (large plan replies, inline
           meshes) are split into fragments of this size, which IP fragments further
           to the link's MTU. -->
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
      <!-- The participant lease, as graspd's writers' liveliness lease (2 s): with
           Cyclone's default of 10 s, a graspd that hangs (stopped, in a debugger) was
           noticed after 2 s only the first time; once its writers had regained
           liveliness, their loss waited for the participant lease. Participants
           announce themselves every 0.5 s (Cyclone's default: 80 % of the lease, which
           would leave an idle client 0.4 s of slack on a loaded machine). -->
      <LeaseDuration>2s</LeaseDuration>
      <SPDPInterval>500ms</SPDPInterval>
      <Peers>
        <!-- Every host running graspd or a client. -->
        <Peer address="192.168.10.20"/>  <!-- planning server -->
        <Peer address="192.168.10.31"/>  <!-- robot controller -->
        <Peer address="192.168.10.40"/>  <!-- operator workstation -->
      </Peers>
    </Discovery>
    <Internal>
      <!-- Needed for interoperability with Fast DDS readers. -->
      <GenerateKeyhash>true</GenerateKeyhash>
    </Internal>
    <SharedMemory>
      <Enable>false</Enable>
    </SharedMemory>
  </Domain>
</CycloneDDS>
