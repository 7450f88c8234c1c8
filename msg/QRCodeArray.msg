# Every QR code qrreader read in one image. Published for every processed frame, with no codes when
# the frame holds none.
std_msgs/Header header          # stamp and frame_id copied from the image
QRCode[] codes
