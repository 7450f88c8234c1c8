<launch>
  <!-- Demo: replays the shipped bag through qrreader.launch and prints every code read, one line each.
       loop:=false (default) plays the bag once and then ends the whole launch by itself. -->
  <arg name="bag" default="$(find qrreader)/test/bags/demo.bag"/>
  <arg name="loop" default="false" doc="true: replay until Ctrl-C; false: play once, then stop everything"/>
  <arg name="rate" default="1.0" doc="playback speed factor"/>
  <arg name="backend" default="" doc="auto | opencl | numpy; empty: as in config/qrreader.yaml"/>
  <arg name="end_launch" default="true"
       doc="true: the printer is required, its exit ends the launch (roslaunch says so in red); demo.sh passes false and ends it with SIGINT"/>

  <include file="$(find qrreader)/launch/qrreader.launch">
    <arg name="image" value="/camera/image_raw"/>
    <arg name="backend" value="$(arg backend)"/>
  </include>

  <!-- waits until the node has subscribed, then a little longer for the printer -->
  <node pkg="rosbag" type="play" name="player" args="--quiet --wait-for-subscribers -d 2 -r $(arg rate) $(arg bag)"
        unless="$(arg loop)"/>
  <node pkg="rosbag" type="play" name="player" args="--quiet --loop -d 2 -r $(arg rate) $(arg bag)" if="$(arg loop)"/>

  <!-- exits 3 s after the last array (or after 120 s); required, that ends the launch -->
  <node pkg="qrreader" type="qrreader_print" name="printer" output="screen" required="$(arg end_launch)">
    <remap from="qr_codes" to="/qr_codes"/>
    <param name="max_idle" value="3" unless="$(arg loop)"/>
    <param name="timeout" value="120" unless="$(arg loop)"/>
  </node>
</launch>
