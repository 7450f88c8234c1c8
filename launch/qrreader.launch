<launch>
  <!-- Reads QR codes in a camera stream; publishes qrreader/QRCodeArray on qr_codes. -->
  <arg name="image" default="/camera/image_raw"
       doc="image topic to read (with compressed:=true the node subscribes IMAGE/compressed)"/>
  <arg name="compressed" default="" doc="true: sensor_msgs/CompressedImage on IMAGE/compressed; empty: as in config"/>
  <arg name="backend" default="" doc="auto | opencl | numpy; empty: as in config"/>
  <arg name="config" default="$(find qrreader)/config/qrreader.yaml" doc="YAML with the node's parameters"/>
  <arg name="node_name" default="qrreader"/>
  <arg name="output" default="screen" doc="screen | log"/>

  <node pkg="qrreader" type="qrreader_node" name="$(arg node_name)" output="$(arg output)">
    <rosparam file="$(arg config)" command="load"/>
    <!-- after the YAML, so that a given launch argument wins -->
    <param if="$(eval compressed != '')" name="compressed" type="bool" value="$(arg compressed)"/>
    <param if="$(eval backend != '')" name="backend" type="str" value="$(arg backend)"/>
    <remap from="image" to="$(arg image)"/>
  </node>
</launch>
