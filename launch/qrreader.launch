<launch>
  <!-- Reads QR codes in a camera stream; publishes qrreader/QRCodeArray on qr_codes (and poses, TF,
       ~debug_image, barcode, ~markers as configured: README). -->
  <arg name="image" default="/camera/image_raw"
       doc="image topic to read (with image_transport:=compressed the node subscribes IMAGE/compressed)"/>
  <arg name="image_transport" default="" doc="raw | compressed; empty: as in config"/>
  <arg name="compressed" default="" doc="true: the same as image_transport:=compressed (older name); empty: as in config"/>
  <arg name="backend" default="" doc="auto | opencl | numpy; empty: as in config"/>
  <arg name="effort" default="" doc="fast | balanced | thorough; empty: as in config"/>
  <arg name="deadline_ms" default="" doc="per frame, ms (0: none); empty: as in config"/>
  <arg name="camera_info" default=""
       doc="sensor_msgs/CameraInfo topic for poses; empty: the camera_info beside IMAGE (/cam/image_raw -> /cam/camera_info)"/>
  <arg name="code_size" default="" doc="side of the codes, metres, for their poses; empty: as in config (0: no pose)"/>
  <arg name="config" default="$(find qrreader)/config/qrreader.yaml" doc="YAML with the node's parameters"/>
  <arg name="node_name" default="qrreader"/>
  <arg name="output" default="screen" doc="screen | log"/>

  <node pkg="qrreader" type="qrreader_node" name="$(arg node_name)" output="$(arg output)">
    <rosparam file="$(arg config)" command="load"/>
    <!-- after the YAML, so that a given launch argument wins -->
    <param if="$(eval image_transport != '')" name="image_transport" type="str" value="$(arg image_transport)"/>
    <param if="$(eval compressed != '')" name="compressed" type="bool" value="$(arg compressed)"/>
    <param if="$(eval backend != '')" name="backend" type="str" value="$(arg backend)"/>
    <param if="$(eval effort != '')" name="effort" type="str" value="$(arg effort)"/>
    <param if="$(eval deadline_ms != '')" name="deadline_ms" type="double" value="$(arg deadline_ms)"/>
    <param if="$(eval code_size != '')" name="code_size" type="double" value="$(arg code_size)"/>
    <remap from="image" to="$(arg image)"/>
    <remap if="$(eval camera_info != '')" from="camera_info" to="$(arg camera_info)"/>
  </node>
</launch>
