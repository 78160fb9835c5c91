<?xml version="1.0" encoding="UTF-8"?>
<!-- graspd's loopback-only Cyclone DDS 0.10 configuration, the default of graspd and
     graspctl when CYCLONEDDS_URI is unset. Every packet stays on 127.0.0.1:
     the only interface is loopback, multicast is off, and peers are found by unicast
     discovery on 127.0.0.1 (one port per participant index).
     Cyclone 0.10.2 admits one process fewer than MaxAutoParticipantIndex per domain
     and host; raise it for more concurrent clients. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface address="127.0.0.1"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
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
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Internal>
      <!-- Send key hashes, so that other vendors' readers (Fast DDS) route disposes
           and unregisters of the catalogue's instances correctly. -->
      <GenerateKeyhash>true</GenerateKeyhash>
    </Internal>
    <SharedMemory>
      <Enable>false</Enable>
    </SharedMemory>
  </Domain>
</CycloneDDS>
